# The paper's strategy A (section 5.2, Fig. 8 top): baseline training of the whole network on the five
# complex objects (15 epochs), then the six simple objects one at a time in the paper's order with the CNN
# frozen and online EWC on the FCC (7 epochs each).
# Run: python scripts/train.py --config configs/sequence/paper_complex_first.yaml
name: paper_complex_first
output_dir: runs/train/paper_complex_first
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
  epochs: 15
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
  - {name: baseline_complex, mode: baseline, objects: [hammer, modified_t_shape, modified_box, cup, scissors], epochs: 15}
  - {name: bar, mode: continual, objects: [bar], epochs: 7}
  - {name: sphere, mode: continual, objects: [sphere], epochs: 7}
  - {name: triangle, mode: continual, objects: [triangle], epochs: 7}
  - {name: cylinder, mode: continual, objects: [cylinder], epochs: 7}
  - {name: box, mode: continual, objects: [box], epochs: 7}
  - {name: t_shape, mode: continual, objects: [t_shape], epochs: 7}
