"""Stable-Baselines3 agents on GraspTuple-v0 (agents) and the RL-vs-supervised comparison (comparison).
"""

from learners.rl.agents import (
    BudgetEvaluationCallback, CONTRIB_CANDIDATES, EXPLORATION_NOISE_STD, FEATURES, GraspFeaturesExtractor,
    OFF_POLICY_DEFAULTS, ON_POLICY_DEFAULTS, RLConfig, SAME_STEP_VECTOR_KWARGS, SB3_ALGORITHMS, TrainingResult,
    VEC_ENVS, agent_actions, algorithm_class, algorithm_kwargs, available_algorithms, available_memory_bytes,
    build_agent, check_replay_memory, checkpoint_image_size, env_replay_buffer_bytes, evaluate_agent,
    evaluate_random_policy, grasping_policy_kwargs, make_training_env, measure_env_throughput,
    replay_buffer_bytes, scores_record, tensorboard_available, train_agent, trials_per_cycle,
    uniform_random_policy, usable_trials
)
from learners.rl.comparison import (
    COMPARISON_AGENTS, ComparisonConfig, PROTOCOL, comparison_curves, comparison_table,
    rebuild_comparison_report, run_comparison, write_comparison_report
)

__all__ = [
    "BudgetEvaluationCallback", "COMPARISON_AGENTS", "CONTRIB_CANDIDATES", "ComparisonConfig",
    "EXPLORATION_NOISE_STD", "FEATURES", "GraspFeaturesExtractor", "OFF_POLICY_DEFAULTS", "ON_POLICY_DEFAULTS",
    "PROTOCOL", "RLConfig", "SAME_STEP_VECTOR_KWARGS", "SB3_ALGORITHMS", "TrainingResult", "VEC_ENVS",
    "agent_actions", "algorithm_class", "algorithm_kwargs", "available_algorithms", "available_memory_bytes",
    "build_agent", "check_replay_memory", "checkpoint_image_size", "comparison_curves", "comparison_table",
    "env_replay_buffer_bytes", "evaluate_agent", "evaluate_random_policy", "grasping_policy_kwargs",
    "make_training_env", "measure_env_throughput", "rebuild_comparison_report", "replay_buffer_bytes",
    "run_comparison", "scores_record", "tensorboard_available", "train_agent", "trials_per_cycle",
    "uniform_random_policy", "usable_trials", "write_comparison_report"
]
