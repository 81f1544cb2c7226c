"""The stages of a reproduction run, one module each: what the stage runs, the small frozen result it
returns, and the report section, figures and targets that read that result.

``data`` (stores, held-out scenes), ``strategies`` (A, B and their naive fine-tuning), ``baselines`` (joint
training, the policy baselines), ``arm_check``, ``generated``, ``clutter`` (the clutter network, the clearing
benchmark), ``feature_sources``, ``feature_pictures``; ``training`` holds what the training stages share.
"""
