# The paper's experiment (sections 5.1-5.2, Fig. 8) with every baseline and the feature-source comparison:
#   python scripts/reproduce.py --preset paper        (budget: <= 30 min on 2 cores; report in runs/paper/)
# 1000 quasi-random trials per object (10 per scene), the paper's optimiser and epochs (Adam 1e-3, 4 images per
# batch, 15 baseline epochs, 7 per continual task), 50 held-out scenes per object, top-4 proposals.
# Images are 64 x 64 (not the learner's 128 default) to fit the budget on 2 cores: collection and the
# evaluation's renders are ~1.7x faster and training ~3x; the CNN has 3 stride-2 blocks so that the Grasping
# Features are the same 8 x 8 x 32 map (2048 values) that the 128-pixel network with 4 blocks feeds its FCC.
name: paper
output_root: runs
simple_objects: [bar, sphere, triangle, cylinder, box, t_shape]
complex_objects: [hammer, modified_t_shape, modified_box, cup, scissors]
strategies: [A, B]
data:
  trials_per_object: 1000
  trials_per_scene: 10
  seed: 0
  image_size: 64
  robot: gripper          # same outcomes as the UR-10 in most cases, ~10x faster
  min_positives: 0
  workers: 2
  cache_dir: runs/data
model:
  grid_size: 16                 # chosen
  channels: [16, 32, 32]
  fcc_hidden: [256]
  theta_encoding: cos_sin
  dropout: 0.0
  depth_scale: 0.05
train:
  lr: 0.001
  betas: [0.9, 0.999]
  batch_size: 4
  seed: 0
  num_threads: 1          # as fast as 2 at batch 4, and robust when other processes share the cores
  lambda_position: 1.0
  lambda_orientation: 0.3 # chosen
  lambda_confidence: 5.0  # chosen
# The settings below marked "chosen" were picked on strategy B over 40 validation scenes per object from
# evaluation seed 2 (never the report's seed 1), 1000 trials per object; each figure is mean success@1 / mean
# success@4 / lowest object's success@4 over the 11 objects, from
#   python scripts/reproduce.py --preset paper --name NAME --output-root runs/validation --set strategies=[B]
#     --set baselines=[] --set feature_sources.sources=[] --set pictures.objects=[] --set evaluation.seed=2
#     --set evaluation.scenes_per_object=40 [--set KEY=VALUE for the variant]
# - the previous preset (quarter-turn rotations, 8 x 8 grid, eq. (1) lambdas 1/1/1, lambda_reg 10000):
#   0.548 / 0.811 / 0.42 (cup);
# - this preset (rotations + mirroring, 16 x 16 grid, lambda_confidence 5, lambda_orientation 0.3,
#   lambda_reg 1000): 0.661 / 0.909 / 0.55 (hammer);
# - this preset with lambda_reg 10000: 0.600 / 0.886 / 0.47 (hammer); with the 8 x 8 grid: 0.689 / 0.882 / 0.53 (cup).
# With lambda_reg 10000 learning a new object added 0.000 to its own success@4 (learning gain, see the report):
# the FCC barely moved, which is why forgetting looked small (with lambda_reg 1000 the gain is 0.030 at success@4
# and 0.095 at success@1). Earlier, on 20 scenes per object with the previous preset, the paper's direct theta
# regression lost to cos_sin (0.436 vs 0.555 success@1). The paper gives no lambdas and does not augment: the
# report lists these deviations.
ewc: {lambda_reg: 1000.0, gamma: 1.0}            # chosen
baseline_epochs: 15
continual_epochs: 7
val_fraction: 0.1
augment: dihedral                                 # chosen: random quarter turns and left-right mirroring
evaluation:
  scenes_per_object: 50
  proposals: 4
  seed: 1
  workers: 2
  robot: gripper
  arm_check: [strategy_A, strategy_B, joint]   # these final networks are run again by the UR-10 arm on the same scenes
baselines: [naive, joint, quasi_random, analytic]
feature_sources:
  sources: [grasping, visual, random]
  trials_per_object: [100, 300, 1000]
  epochs: 15
  visual_epochs: 15
  visual_batch_size: 16
pictures:
  objects: [hammer, cup]
  depth_noise: 0.003
# zero-shot on generated objects nothing was trained on (grasp_env.objects.generated), beside the policy baselines
generated:
  objects: generated:eval
  scenes_per_object: 20
  methods: [strategy_B, joint]
# strategy B again on the same 50 held-out scenes per object under the default domain randomization (one more
# evaluation of one network; the best preset also trains a network under it)
robustness:
  methods: [strategy_B]
  randomization: default
# the clearing benchmark (learners.evaluation.clearing, VGN's clutter removal): 100 rounds of 5 objects per layout
# for strategy B and `clutter` (this preset's model and training on the single-object store + 4000 quasi-random
# clutter trials per layout), beside the policy baselines; the headline also on the generated objects. The
# threshold 0 (never decline) was chosen on validation seed 0 for the best preset's clutter network.
clutter:
  rounds: 100
  num_objects: 5
  layouts: [pile, packed]
  methods: [strategy_B, clutter]
  threshold: 0.0
  trials_per_layout: 4000
  trials_per_scene: 10
  data_seed: 11
  analytic_avoid_failed: [10, 90]   # chosen on validation seed 0 (best.yaml); avoid_failed, validated on the best
                                    # preset's network only, stays off here
  generated_objects: generated:eval
  headline: clutter
  picture_methods: [clutter]
