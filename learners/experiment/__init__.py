"""The paper's experiment end to end: the run (run), what it found (findings), its report (report) and figures
(figures, pictures), provenance (provenance) and runs side by side (run_comparison).
"""

from learners.experiment.figures import (
    Curve, RANK_COLOURS, plot_feature_pictures, plot_grouped, plot_learning_curves, plot_matrix,
    plot_success_histogram
)
from learners.experiment.findings import (
    CLEARING_TARGETS, EVERY_OBJECT_AT_K, FIRST_TRY_MARGIN, FIRST_TRY_MEAN, GENERATED_FIRST_TRY, TRIAL_BUDGET,
    WALL_BUDGET_S, add_findings, deviations, paper_observations, targets
)
from learners.experiment.pictures import (
    compute_pictures, feature_map, peak_statistics
)
from learners.experiment.provenance import (
    PACKAGES, data_key, grasp_env_fingerprint, machine, versions
)
from learners.experiment.report import (
    METHOD_LABELS, PUBLISHED_CLEARING, ROUND_ENDS, SECTIONS, SETTINGS, SOURCE_LABELS, arm_check_markdown,
    build_markdown, clutter_markdown, comparison_markdown, continual_markdown, data_markdown,
    feature_source_curves, feature_sources_markdown, findings_markdown, generated_markdown, header_markdown,
    headline, headline_markdown, make_figures, per_object_markdown, pictures_markdown, provenance_markdown,
    read_results, score_table_markdown, training_markdown, write_report
)
from learners.experiment.run import (
    CLEARING_BASELINES, CLUTTER_LAYOUTS, ClutterSpec, DataSpec, EvaluationSpec, ExperimentConfig,
    FEATURE_SOURCES, FeatureSourcesSpec, GeneratedSpec, Log, PicturesSpec, STRATEGIES, ensure_clutter_data,
    ensure_data, load_compared_runs, rebuild_report, run_experiment
)
from learners.experiment.run_comparison import (
    COMPARED_NETWORKS, COMPARED_POLICIES, compare_runs, comparison_rows, pooled_interval
)

__all__ = [
    "CLEARING_BASELINES", "CLEARING_TARGETS", "CLUTTER_LAYOUTS", "COMPARED_NETWORKS", "COMPARED_POLICIES",
    "ClutterSpec", "Curve", "DataSpec", "EVERY_OBJECT_AT_K", "EvaluationSpec", "ExperimentConfig",
    "FEATURE_SOURCES", "FIRST_TRY_MARGIN", "FIRST_TRY_MEAN", "FeatureSourcesSpec", "GENERATED_FIRST_TRY",
    "GeneratedSpec", "Log", "METHOD_LABELS", "PACKAGES", "PUBLISHED_CLEARING", "PicturesSpec", "RANK_COLOURS",
    "ROUND_ENDS", "SECTIONS", "SETTINGS", "SOURCE_LABELS", "STRATEGIES", "TRIAL_BUDGET", "WALL_BUDGET_S",
    "add_findings", "arm_check_markdown", "build_markdown", "clutter_markdown", "compare_runs",
    "comparison_markdown", "comparison_rows", "compute_pictures", "continual_markdown", "data_key",
    "data_markdown", "deviations", "ensure_clutter_data", "ensure_data", "feature_map", "feature_source_curves",
    "feature_sources_markdown", "findings_markdown", "generated_markdown", "grasp_env_fingerprint",
    "header_markdown", "headline", "headline_markdown", "load_compared_runs", "machine", "make_figures",
    "paper_observations", "peak_statistics", "per_object_markdown", "pictures_markdown",
    "plot_feature_pictures", "plot_grouped", "plot_learning_curves", "plot_matrix", "plot_success_histogram",
    "pooled_interval", "provenance_markdown", "read_results", "rebuild_report", "run_experiment",
    "score_table_markdown", "targets", "training_markdown", "versions", "write_report"
]
