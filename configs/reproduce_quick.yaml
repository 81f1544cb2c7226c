# The README's main job: the whole pipeline of configs/reproduce_paper.yaml (same stages, model, optimiser and
# epochs) on less data and fewer scenes, within 5 minutes on 2 cores:
#   python scripts/reproduce.py --preset quick        (report in runs/quick/)
# 200 trials per object instead of 1000, 10 held-out scenes per object instead of 50, learning curves at
# 20/60/200 trials per new object. Its scores are far noisier (see the Wilson intervals) and lower than the
# paper preset's: it shows the pipeline, not the paper's figures.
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
  scenes_per_object: 10
  proposals: 4
  seed: 1
  workers: 2
  robot: gripper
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
