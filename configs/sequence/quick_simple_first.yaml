# A short version of strategy B for smoke runs: the same sequence with fewer epochs (5, then 2 per task).
# Run: python scripts/train.py --config configs/sequence/quick_simple_first.yaml
name: quick_simple_first
output_dir: runs/train/quick_simple_first
model:
  image_size: [128, 128]
  grid_size: 8
  channels: [16, 32, 64, 32]
  fcc_hidden: [256]
  theta_encoding: cos_sin      # measured better than direct regression, see scripts/bench/bench_learner.py
  dropout: 0.0
  depth_scale: 0.05            # metres of height above the table that map to 1
train:
  lr: 0.001
  betas: [0.9, 0.999]
  batch_size: 4                # images; every trial of an image is a target
  epochs: 5
  lambda_position: 1.0
  lambda_orientation: 1.0
  lambda_confidence: 1.0
  empty_cell_weight: 0.1
  seed: 0
  num_threads: 2
  device: auto
ewc:
  lambda_reg: 1000.0
  gamma: 1.0
data:
  pattern: runs/data/{object}.h5   # one store file per object (the collector's output)
  val_fraction: 0.1
  augment: false               # the paper does not augment; quarter-turn rotations raised synthetic success@1 from 0.58 to 0.96
tasks:
  - {name: baseline_simple, mode: baseline, objects: [bar, sphere, triangle, cylinder, box, t_shape], epochs: 5}
  - {name: hammer, mode: continual, objects: [hammer], epochs: 2}
  - {name: modified_t_shape, mode: continual, objects: [modified_t_shape], epochs: 2}
  - {name: modified_box, mode: continual, objects: [modified_box], epochs: 2}
  - {name: cup, mode: continual, objects: [cup], epochs: 2}
  - {name: scissors, mode: continual, objects: [scissors], epochs: 2}
