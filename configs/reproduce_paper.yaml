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
  grid_size: 8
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
# lambda_reg and augment were chosen on simulator data (strategy B, 1000 trials per object, 20 validation scenes per
# object from evaluation seed 2, not the report's seed 1, where an earlier look at 20 scenes per object pointed the
# same way): mean success@1 / success@4 / average forgetting were
# 0.418 / 0.700 / 0.090 with lambda 1000 and no augmentation, 0.418 / 0.741 / 0.070 with lambda 10000,
# 0.550 / 0.795 / 0.065 with quarter-turn rotations, 0.555 / 0.814 / 0.035 with both; with both, the paper's direct
# theta regression instead of cos_sin gave 0.436 / 0.664 / 0.060. The paper gives no lambda and does not augment:
# the report lists these deviations.
ewc: {lambda_reg: 10000.0, gamma: 1.0}
baseline_epochs: 15
continual_epochs: 7
val_fraction: 0.1
augment: true
evaluation:
  scenes_per_object: 50
  proposals: 4
  seed: 1
  workers: 2
  robot: gripper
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
