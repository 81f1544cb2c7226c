# The paper's method on the quick budget: the whole pipeline of configs/reproduce/paper.yaml (same stages,
# model, optimiser and epochs) on less data and fewer scenes, within about 5 minutes on 2 cores:
#   python scripts/reproduce.py --preset quick_paper        (report in runs/quick_paper/)
# 200 trials per object instead of 1000, 10 held-out scenes per object instead of 50, learning curves at
# 20/60/200 trials per new object. Its scores are far noisier (see the Wilson intervals) and lower than the
# paper preset's: it shows the pipeline, not the paper's figures.
name: quick_paper
output_root: runs
simple_objects: [bar, sphere, triangle, cylinder, box, t_shape]
complex_objects: [hammer, modified_t_shape, modified_box, cup, scissors]
strategies: [A, B]
data:
  trials_per_object: 200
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
  scenes_per_object: 10
  proposals: 4
  seed: 1
  workers: 2
  robot: gripper
  arm_check: [strategy_B]   # these final networks are run again by the UR-10 arm on the same scenes
baselines: [naive, joint, quasi_random, analytic]
feature_sources:
  sources: [grasping, visual, random]
  trials_per_object: [20, 60, 200]
  epochs: 15
  visual_epochs: 15
  visual_batch_size: 16
pictures:
  objects: [hammer, cup]
  depth_noise: 0.003
# zero-shot on generated objects nothing was trained on (grasp_env.objects.generated), beside the policy baselines
generated:
  objects: generated:eval
  scenes_per_object: 3
  methods: [strategy_B]
# the clearing benchmark (learners.evaluation.clearing, VGN's clutter removal) on few rounds: strategy B and a network trained
# on single + 200 clutter trials per layout, beside the policy baselines
clutter:
  rounds: 10
  num_objects: 5
  layouts: [pile, packed]
  methods: [strategy_B, clutter]
  threshold: 0.0
  trials_per_layout: 200
  trials_per_scene: 10
  data_seed: 11
  analytic_avoid_failed: [10, 90]   # chosen on validation seed 0 (best.yaml); avoid_failed, validated on the best
                                    # preset's network only, stays off here
  headline: clutter
  picture_methods: [clutter]
