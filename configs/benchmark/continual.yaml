# Hyper-parameters of the continual benchmark's strategies, per suite (scripts/continual_benchmark.py --config).
# They are to be chosen on evaluation seed 2 (--eval-seed 2), never on the report's seed 1.
#
# quick: NOT yet chosen on validation. The values below are the strategies' defaults. A first validation pass
# (training seed 0, evaluation seed 2, 30 scenes per object) at the lower values was cut short by the time
# available; its figures (final success@1 / mean forgetting success@1):
#   ewc lambda_reg 100: 0.175 / 0.067   ewc_offline lambda_reg 100: 0.167 / 0.089
#   si c 1: 0.208 / 0.044               mas lambda_reg 1: 0.233 / 0.022
# The comparison with the higher values (ewc 1000, si 50, mas 50, lwf 20, packnet 0.7) was not run.
quick:
  naive: {}
  ewc: {lambda_reg: 1000.0, gamma: 1.0}
  ewc_offline: {lambda_reg: 1000.0}
  si: {c: 1.0, xi: 0.1}
  mas: {lambda_reg: 1.0, gamma: 1.0}
  lwf: {lambda_distill: 1.0}
  replay: {buffer_size: 100, per_batch: 2}
  replay_ewc: {buffer_size: 100, per_batch: 2, lambda_reg: 1000.0}
  packnet: {keep_fraction: 0.5}
# paper_a, paper_b, hard: not run (hours of compute each); the strategies take their defaults, and online EWC the
# paper's lambda 1000 (paper suites) / 100 (hard, chosen in configs/sequence/hard_continual.yaml) when given here.
hard:
  ewc: {lambda_reg: 100.0, gamma: 1.0}
  replay_300x4: {strategy: replay, buffer_size: 300, per_batch: 4}   # the method chosen on paper_a / paper_b
  replay_ewc: {buffer_size: 100, per_batch: 2, lambda_reg: 100.0}
# paper_a, paper_b: the best preset's strategies A and B (configs/reproduce/best.yaml's recipe and data).
# Validation (evaluation seed 2, 30 scenes per object, training seed 0, final checkpoint only):
#   python scripts/continual_benchmark.py --suite paper_a --strategies naive ewc replay_300x4 replay_ewc_300x4 \
#       --seeds 0 --eval-seed 2 --scenes 30 --final-only --no-joint --out runs/benchmark/val_paper_a  (and paper_b)
# mean success@1 / mean success@4 / lowest object success@4:
#   paper_a: naive 0.833 / 0.958 / 0.70 (cup), ewc 0.752 / 0.948 / 0.80 (hammer),
#            replay_300x4 0.939 / 1.000 / 1.00, replay_ewc_300x4 0.791 / 0.955 / 0.77 (hammer)
#   paper_b: naive 0.821 / 0.973 / 0.77 (hammer), ewc 0.824 / 0.961 / 0.67 (cup),
#            replay_300x4 0.912 / 0.991 / 0.90 (hammer), replay_ewc_300x4 0.830 / 0.958 / 0.60 (cup)
# Then (--strategies replay_1100x4, out runs/benchmark/val2_<suite>): replay_1100x4 (every earlier scene kept)
#   paper_a 0.924, paper_b 0.945 (mean of the two 0.935 against replay_300x4's 0.926: A -0.015, B +0.033, both
#   within the about 0.02 standard error of 330 scenes).
# Chosen: replay_300x4 (learners.continual.strategies.CHOSEN_STRATEGY, the best preset's `continual`): the buffer of
# 1100 was not better beyond that noise on the two suites together, and holds 3.7x the scenes.
paper_a: &paper
  ewc: {lambda_reg: 1000.0, gamma: 1.0}
  replay_300x4: {strategy: replay, buffer_size: 300, per_batch: 4}
  replay_ewc_300x4: {strategy: replay_ewc, buffer_size: 300, per_batch: 4, lambda_reg: 1000.0}
  replay_1100x4: {strategy: replay, buffer_size: 1100, per_batch: 4}
paper_b: *paper
