# A continual sequence whose every task is hard for the network it continues, the best preset's
# joint network (run `python scripts/reproduce.py --preset best` first: it writes the checkpoint and the 11 objects'
# store named below). Three generated hammers with strongly off-centre mass, one task each, chosen as the three
# hardest of gen_hard_000..119 for that network on validation scenes only (evaluation seeds 2 and 3, never the
# report's seed 1; top-4 with the best preset's test-time symmetries and distinct proposals), from:
#   python scripts/evaluate.py --checkpoint runs/best/train/joint/checkpoint.pt --objects generated:hard:120 \
#       --scenes 10 --seed 2 --symmetries --min-distance 3 --min-angle 30
# (then 30 scenes of seed 3 for the 11 lowest). Pooled over those 40 scenes their zero-shot success@4 is 0.70,
# 0.70 and 0.725 (success@1 0.10, 0.10, 0.075): none of the 120 was as hard as the zero-shot success@4 <= 0.6 aimed for.
# Their 1000 quasi-random trials each (the built-in objects' budget):
#   python scripts/collect.py --objects gen_hard_026 gen_hard_086 gen_hard_100 --trials 1000 --trials-per-scene 10 \
#       --seed 0 --image-size 64 --out runs/hard/data/grasps.h5
# The four methods, each from this file (README, "A hard continual sequence"):
#   online EWC:        python scripts/train.py --config configs/sequence/hard_continual.yaml
#   naive fine-tuning: ... --lambda-reg 0 --output-dir runs/hard/naive
#   experience replay: ... --lambda-reg 0 --set replay.buffer_size=100 --set replay.per_batch=2 --output-dir runs/hard/replay
#   joint training:    python scripts/train.py --config configs/sequence/hard_joint.yaml
# Training and data settings: the best preset's (configs/reproduce/best.yaml), 7 epochs per continual task; EWC below.
name: hard_ewc
output_dir: runs/hard/ewc
init_checkpoint: runs/best/train/joint/checkpoint.pt
model: null                    # the checkpoint's architecture
train:
  lr: 0.001
  betas: [0.9, 0.999]
  batch_size: 4
  epochs: 7
  lambda_position: 1.0
  lambda_orientation: 0.3
  lambda_confidence: 5.0
  confidence_loss: bce
  seed: 0
  num_threads: 1
# lambda 100, chosen on validation scenes (seed 2, 20 per object) among the best preset's 1000, 100 and 10: gain /
# forgetting (largest) at success@1 +0.017 / 0.004 (0.10), +0.200 / 0.012 (0.10), +0.333 / 0.069 (0.60); at
# success@4 +0.100 / 0.023 (0.25), +0.083 / 0.000 (0.05), +0.167 / 0.015 (0.10)
ewc: {lambda_reg: 100.0, gamma: 1.0}
data:
  paths: [runs/hard/data/grasps.h5]
  val_fraction: 0.0
  augment: dihedral
tasks:
  - {name: gen_hard_026, mode: continual, objects: [gen_hard_026]}
  - {name: gen_hard_086, mode: continual, objects: [gen_hard_086]}
  - {name: gen_hard_100, mode: continual, objects: [gen_hard_100]}
