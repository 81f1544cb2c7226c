"""Evaluation: closed-loop evaluation on held-out scenes and continual-learning metrics (closed_loop), and the
clearing benchmark (clearing).
"""

from learners.evaluation.clearing import (
    ANALYTIC_ORDER, BENCHMARK_HEADER, ClearingNetworkPolicy, END_ORDER, baseline_policies,
    check_rounds_held_out, clearing_scores, draw_round, format_benchmark_row, run_benchmark, run_clearing,
    score_cells
)
from learners.evaluation.closed_loop import (
    HELDOUT_TAG, HeldOutScene, MAX_PROPOSALS, NO_PROPOSAL, POLICY_TAG, SceneOutcome, SceneTrialsJob,
    TrialRunner, Z_95, check_disjoint, check_heldout_against_training, continual_metrics, evaluate_network,
    first_success_ranks, heldout_seed, heldout_seeds, make_env, make_heldout_scenes, mean_success_at,
    network_actions, object_key, per_object_scores, policy_actions, policy_rng, proposal_options,
    run_scene_trials, scene_pose_key, store_scene_keys, success_at_k, table_objects, wilson_interval
)

__all__ = [
    "ANALYTIC_ORDER", "BENCHMARK_HEADER", "ClearingNetworkPolicy", "END_ORDER", "HELDOUT_TAG", "HeldOutScene",
    "MAX_PROPOSALS", "NO_PROPOSAL", "POLICY_TAG", "SceneOutcome", "SceneTrialsJob", "TrialRunner", "Z_95",
    "baseline_policies", "check_disjoint", "check_heldout_against_training", "check_rounds_held_out",
    "clearing_scores", "continual_metrics", "draw_round", "evaluate_network", "first_success_ranks",
    "format_benchmark_row", "heldout_seed", "heldout_seeds", "make_env", "make_heldout_scenes",
    "mean_success_at", "network_actions", "object_key", "per_object_scores", "policy_actions", "policy_rng",
    "proposal_options", "run_benchmark", "run_clearing", "run_scene_trials", "scene_pose_key", "score_cells",
    "store_scene_keys", "success_at_k", "table_objects", "wilson_interval"
]
