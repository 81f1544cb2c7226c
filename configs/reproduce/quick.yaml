# The README's main job: the best preset's recipe (configs/reproduce/best.yaml: the conv head with angle bins,
# test-time symmetries, distinct proposals, the clutter network from the joint network's weights) on a small
# budget, in about 4 minutes on 2 cores (`time python scripts/reproduce.py --preset quick`: 204 s on an idle 2-core
# machine with its data already collected, at the commit that added replay to the strategies and the robustness
# stage; 191 s from an empty runs/ before them; the 180 s aimed at is not reached):
#   python scripts/reproduce.py --preset quick        (report in runs/quick/)
# 200 trials per object instead of 1000, 8 held-out scenes per object instead of 50, 200 clutter trials per
# layout, 8 clearing rounds per layout and fewer epochs for each continual task and the clutter network (7 to 5
# and 14 to 7: with the best preset's epochs, 10 scenes and 10 rounds the run took 219 s on an idle 2-core
# machine). The stages that explain the paper rather than show the method (naive fine-tuning, the quasi-random
# policy, feature sources and pictures, generated objects, the UR-10 arm check) are left to the paper and best
# presets. The paper's own method on the same budget: --preset quick_paper.
# Its scores are far noisier than the best preset's (see the intervals): it shows the method, not its final
# figures.
name: quick
output_root: runs
simple_objects: [bar, sphere, triangle, cylinder, box, t_shape]
complex_objects: [hammer, modified_t_shape, modified_box, cup, scissors]
strategies: [A, B]
data:
  trials_per_object: 200
  trials_per_scene: 10
  seed: 0
  image_size: 64
  robot: gripper
  min_positives: 0
  workers: 2
  cache_dir: runs/data
model:                          # the best preset's
  grid_size: 16
  channels: [32, 64]
  head: conv
  angle_bins: 16
  angle_harmonics: 2
  fcc_hidden: [256]
  theta_encoding: cos_sin
  dropout: 0.0
  depth_scale: 0.05
train:                          # the best preset's
  lr: 0.001
  betas: [0.9, 0.999]
  batch_size: 4
  seed: 0
  num_threads: 1
  lambda_position: 1.0
  lambda_orientation: 0.3
  lambda_confidence: 5.0
  confidence_loss: bce
ewc: {lambda_reg: 1000.0, gamma: 1.0}
continual: {strategy: replay, buffer_size: 300, per_batch: 4}   # the best preset's
baseline_epochs: 15
continual_epochs: 5                # the best preset's 7, cut to fit the budget
val_fraction: 0.0
augment: dihedral
evaluation:
  scenes_per_object: 8
  proposals: 4
  seed: 1
  workers: 2
  robot: gripper
  arm_check: []
  test_time_symmetries: true    # the best preset's
  min_distance_px: 3.0
  min_angle_deg: 30.0
baselines: [joint, analytic]
feature_sources:
  sources: []
  trials_per_object: [20, 60, 200]
pictures:
  objects: []
generated:
  scenes_per_object: 0
# joint again on the same 8 held-out scenes per object under the default domain randomization: the stage took 8.0 s
# of a run of this preset (strategies and clutter off, 2 cores at load average 3-3.8); no randomized network here
robustness:
  methods: [joint]
  randomization: default
clutter:
  rounds: 8
  num_objects: 5
  layouts: [pile, packed]
  methods: [clutter]
  threshold: 0.0
  trials_per_layout: 200
  trials_per_scene: 10
  data_seed: 11
  init_from: joint
  epochs: 7                     # the best preset's 14, cut to fit the budget
  avoid_failed: [3, 30]
  analytic_avoid_failed: [10, 90]
  headline: clutter
  picture_methods: [clutter]
headline: joint
compare_with: []
