# The strongest learned method found on the paper preset's data budget and data (the same collection: 1000
# quasi-random trials per built-in object, 10 per scene, seed 0, 64 px; reused from runs/data/), in the paper
# preset's report layout (strategies A and B, naive fine-tuning, joint training, the policy baselines, feature
# sources), compared with runs/paper (run `--preset paper` first):
#   python scripts/reproduce.py --preset best          (report in runs/best/)
# Its headline method is joint training (the headline targets are measured on it): every setting below marked
# "chosen" was picked by training a joint network on those 1000 trials per object and evaluating it on
# validation scenes of evaluation seed 2 (and 3), never the report's seed 1 (30 scenes per object unless said;
# figures are mean success@1 / mean success@4 / lowest object success@4 over the 11 objects). The report lists
# each as a deviation from the paper with its figure (`justification`).
# Measured but not in this preset: rounds of on-policy collection (500 quasi-random trials per object, then two
# rounds of 250 collected by the current network with exploration, within the same 1000 per object) reached
# 0.958 / 1.000 / 1.00 (0.971 / 1.000 / 1.00 on 50 scenes) with the conv head without angle bins, but the
# collection rounds are not wired into scripts/reproduce.py; 128-pixel images (conv head without bins + TTA:
# 0.915 / 1.000 / 1.00 vs 0.873 / 0.991 / 0.90 at 64 px) were not combined with the angle bins within the budget;
# augmentation by any angle did not pay (0.794 / 0.952 / 0.83 vs quarter turns + mirroring 0.785 / 0.958 / 0.87).
name: best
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
  grid_size: 16                 # the conv head's grid is its feature map: 64 px / 2 stride-2 blocks
  channels: [32, 64]
  head: conv                    # chosen
  angle_bins: 16                # chosen
  angle_harmonics: 2            # chosen
  fcc_hidden: [256]             # unused by the conv head
  theta_encoding: cos_sin       # unused with angle bins
  dropout: 0.0
  depth_scale: 0.05
train:
  lr: 0.001
  betas: [0.9, 0.999]
  batch_size: 4
  seed: 0
  num_threads: 1          # as fast as 2 at batch 4, and robust when other processes share the cores
  lambda_position: 1.0
  lambda_orientation: 0.3 # the paper preset's (unused with angle bins)
  lambda_confidence: 5.0  # the paper preset's
  confidence_loss: bce    # chosen
ewc: {lambda_reg: 1000.0, gamma: 1.0}            # the paper preset's (here: the naive controls' settings, at 0)
# Strategies A and B learn each later object with experience replay (chosen): 300 scenes of the earlier tasks kept,
# 4 of them beside every batch of 4 new ones. Chosen on validation seed 2 (30 scenes per object, training seed 0,
# final checkpoint; mean success@1 / mean success@4 / lowest object success@4) with
#   python scripts/continual_benchmark.py --suite paper_a --strategies naive ewc replay_300x4 replay_ewc_300x4 \
#       --seeds 0 --eval-seed 2 --scenes 30 --final-only --no-joint --out runs/benchmark/val_paper_a   (and paper_b)
# strategy A: naive 0.833 / 0.958 / 0.70, online EWC (lambda 1000, the paper's) 0.752 / 0.948 / 0.80,
#   replay 0.939 / 1.000 / 1.00, replay + online EWC 0.791 / 0.955 / 0.77;
# strategy B: naive 0.821 / 0.973 / 0.77, online EWC 0.824 / 0.961 / 0.67, replay 0.912 / 0.991 / 0.90,
#   replay + online EWC 0.830 / 0.958 / 0.60; a buffer of every earlier scene (1100) gave A 0.924, B 0.945 mean
#   success@1 (configs/benchmark/continual.yaml: not better beyond the noise of 330 scenes, 3.7x the buffer);
# joint training (the reference, all objects at once): 0.942 / 0.994 / 0.93 (the model.angle_bins figure below).
continual: {strategy: replay, buffer_size: 300, per_batch: 4}
baseline_epochs: 15
continual_epochs: 7
val_fraction: 0.0                                 # train on all 1000 trials per object, as validated
augment: dihedral                                 # the paper preset's: random quarter turns and left-right mirroring
evaluation:
  scenes_per_object: 50
  proposals: 4
  seed: 1
  workers: 2
  robot: gripper
  arm_check: [strategy_B, joint]   # these final networks are run again by the UR-10 arm on the same scenes
  test_time_symmetries: true       # chosen
  min_distance_px: 3.0             # chosen
  min_angle_deg: 30.0              # chosen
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
generated:
  objects: generated:eval
  scenes_per_object: 20
  methods: [strategy_B, joint]
# joint and strategy B again on the same 50 held-out scenes under the default domain randomization, and the
# `randomized` network: joint training on this collection made again under it (docs/guides/sim-to-real.md)
robustness:
  methods: [joint, strategy_B]
  randomization: default
  train_randomized: true
# the clearing benchmark (learners.evaluation.clearing, VGN's clutter removal): 100 rounds of 5 objects per layout
# for joint and `clutter` (the single-object store + 12000 quasi-random clutter trials per layout, trained from
# joint's weights for 14 epochs), beside the policy baselines; the headline also on the generated objects. Chosen
# on validation seed 0 (never the report's seed 1; GSR / DR pile, GSR / DR packed, 40 rounds per layout unless said)
# and seed 2 for single objects (30 scenes per object, mean s@1 / s@4):
# - threshold 0 (never decline), on a clutter network trained from scratch, 20 rounds: 0 gave 0.624 / 0.580,
#   0.829 / 0.870; 0.03 gave 0.655 / 0.570, 0.822 / 0.830; at 0.3 it declines every first image;
# - init_from joint (7 epochs on single + clutter) over from scratch (15 epochs): clearing 0.766 / 0.820,
#   0.866 / 0.870 vs 0.673 / 0.690, 0.846 / 0.905; single objects 0.912 / 0.997 vs 0.906 / 0.997 (joint itself
#   0.942 / 0.994);
# - avoid_failed 3 px / 30 deg (network, from scratch): sum of the four 3.148 vs off 3.114, 6/45 3.134, 10/90
#   3.086; analytic_avoid_failed 10 px / 90 deg: 2.910 vs off 2.749, 3/30 2.848, 6/45 2.878;
# - trials_per_layout 12000 and epochs 14 (from joint, avoid_failed 3/30, commit 755e6e7; the extra 8000 trials per
#   layout of collection seeds 13 pile, 14 packed beside the 4000 of seeds 11 and 12): clearing 0.789 / 0.825,
#   0.921 / 0.985, single objects 0.948 / 0.997; 4000 and 7 epochs (the earlier setting) 0.764 / 0.775,
#   0.888 / 0.950, 0.936 / 0.988; 12000 and 7 epochs 0.789 / 0.825, 0.899 / 0.975, 0.894 / 0.985; 4000 and 14
#   epochs 0.743 / 0.765, 0.937 / 0.965, 0.961 / 0.994 (joint itself 0.936 / 0.994 on single objects).
clutter:
  rounds: 100
  num_objects: 5
  layouts: [pile, packed]
  methods: [joint, clutter]
  threshold: 0.0
  trials_per_layout: 12000
  trials_per_scene: 10
  data_seed: 11
  init_from: joint
  epochs: 14
  avoid_failed: [3, 30]
  analytic_avoid_failed: [10, 90]
  generated_objects: generated:eval
  headline: clutter
  picture_methods: [clutter]
headline: joint
compare_with: [runs/paper]
justification:
  continual: "validation seed 2, final mean success@1, strategy A / B: naive 0.833 / 0.821, online EWC 0.752 / 0.824, replay 0.939 / 0.912, replay + EWC 0.791 / 0.830"
  model.head: "joint training, FCC head (the paper preset) 0.676 / 0.915 / 0.60, conv head 0.852 / 0.979 / 0.77 (squared loss, no angle bins); with 16 angle bins and cross-entropy FCC 0.433 / 0.852 / 0.53, conv 0.785 / 0.958 / 0.87"
  model.angle_bins: "conv head + test-time symmetries: one angle and confidence per cell 0.894 / 0.982 / 0.80 (cross-entropy), 16 bins alone 0.845 / 0.967 / 0.83, 16 bins read from 2 harmonics 0.942 / 0.994 / 0.93 (0.945 / 0.993 / 0.94 on 50 scenes, 0.945 / 0.984 / 0.90 on 50 scenes of seed 3)"
  model.angle_harmonics: "order 1: 0.948 / 0.979 / 0.77, order 2: 0.942 / 0.994 / 0.93, order 4: 0.939 / 0.991 / 0.90 (16 bins, conv head, cross-entropy, test-time symmetries)"
  train.confidence_loss: "16 bins: conv head squared error 0.748 / 0.955 / 0.73, cross-entropy 0.785 / 0.958 / 0.87; FCC squared 0.055 / 0.233 / 0.10, cross-entropy 0.433 / 0.852 / 0.53"
  evaluation.test_time_symmetries: "conv head with 16 bins 0.785 / 0.958 / 0.87 without, 0.845 / 0.967 / 0.83 with; the paper preset's joint FCC 0.676 / 0.915 / 0.60 without, 0.770 / 0.952 / 0.70 with"
  evaluation.min_distance_px: "this preset's network on 50 scenes per object: 0.945 / 0.993 / 0.94 with the plain top-4, 0.945 / 1.000 / 1.00 with distinct grasps (3 px, 30 degrees); an on-policy network of the same architecture on 50 scenes of seed 3: 0.949 / 0.978 / 0.82 plain, 0.949 / 0.996 / 0.98 distinct; distance alone (6 px) lost: 0.785 / 0.958 / 0.87 plain, 0.785 / 0.933 / 0.83"
