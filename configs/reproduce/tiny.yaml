# The smallest end-to-end run of scripts/reproduce.py, for the tests (tests/test_reproduce.py): one simple and
# one complex object, 32 px images, a handful of trials, one epoch, two held-out scenes per object, no workers.
# Its numbers mean nothing; it exercises every stage of the pipeline and the report.
name: tiny
output_root: runs
simple_objects: [bar]
complex_objects: [cup]
strategies: [A, B]
data:
  trials_per_object: 8
  trials_per_scene: 4
  seed: 0
  image_size: 32
  robot: gripper
  min_positives: 0
  workers: 0
  cache_dir: runs/data
model:
  grid_size: 4
  channels: [8, 16]
  fcc_hidden: [32]
  theta_encoding: cos_sin
  depth_scale: 0.05
train:
  batch_size: 4
  seed: 0
  num_threads: 1
ewc: {lambda_reg: 1000.0, gamma: 1.0}
baseline_epochs: 1
continual_epochs: 1
val_fraction: 0.0
augment: true
evaluation:
  scenes_per_object: 2
  proposals: 4
  seed: 1
  workers: 0
  robot: gripper
  arm_check: [strategy_B]
baselines: [naive, joint, quasi_random, analytic]
feature_sources:
  sources: [grasping, visual, random]
  trials_per_object: [4, 8]
  epochs: 1
  visual_epochs: 1
  visual_batch_size: 4
pictures:
  objects: [cup]
  depth_noise: 0.003
# zero-shot on generated objects nothing was trained on (grasp_env.objects.generated), beside the policy baselines
generated:
  objects: generated:eval:2
  scenes_per_object: 1
  methods: [strategy_B, joint]
# the clearing benchmark (learners.evaluation.clearing): a clutter network trained on a few pile and packed trials beside
# strategy B and the policy baselines, one round of two objects per layout, also on two generated objects
clutter:
  rounds: 1
  num_objects: 2
  layouts: [pile, packed]
  methods: [strategy_B, clutter]
  threshold: 0.0
  trials_per_layout: 4
  trials_per_scene: 2
  data_seed: 11
  init_from: joint
  epochs: 2
  avoid_failed: [3, 30]
  analytic_avoid_failed: [10, 90]
  generated_objects: generated:eval:2
  headline: clutter
  picture_methods: [clutter]
# the final networks of strategy B and joint evaluated again on the same held-out scenes under the default domain
# randomization, and the `randomized` network (joint training on the collection made again under it)
robustness:
  methods: [strategy_B, joint]
  randomization: default
  train_randomized: true
