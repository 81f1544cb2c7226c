# The joint-training reference of configs/sequence/hard_continual.yaml: one network trained from scratch on the 11
# built-in objects' trials and the three hard objects' at once, in the best preset's model and training settings
# (15 epochs, as its joint network). Run: python scripts/train.py --config configs/sequence/hard_joint.yaml
name: hard_joint
output_dir: runs/hard/joint
model:
  image_size: [64, 64]
  grid_size: 16
  channels: [32, 64]
  head: conv
  angle_bins: 16
  angle_harmonics: 2
  fcc_hidden: [256]
  theta_encoding: cos_sin
  dropout: 0.0
  depth_scale: 0.05
train:
  lr: 0.001
  betas: [0.9, 0.999]
  batch_size: 4
  epochs: 15
  lambda_position: 1.0
  lambda_orientation: 0.3
  lambda_confidence: 5.0
  confidence_loss: bce
  seed: 0
  num_threads: 1
data:
  paths: [runs/data/11obj_1000t_64px_seed0_d3a5c4ae61ee/grasps.h5, runs/hard/data/grasps.h5]
  val_fraction: 0.0
  augment: dihedral
tasks:
  - {name: joint_hard, mode: baseline}
