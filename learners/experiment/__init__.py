"""The paper's experiment end to end: its configuration (config), the run (run) and its stages (stages), the
typed results and results.json (results), what the run found (findings), its report (report) and figures
(figures, pictures), provenance (provenance) and runs side by side (run_comparison).
"""

from learners.experiment.config import (
    BASELINES, CLEARING_BASELINES, CLUTTER_LAYOUTS, FEATURE_SOURCES, STRATEGIES, ClutterSpec, DataSpec,
    EvaluationSpec, ExperimentConfig, FeatureSourcesSpec, GeneratedSpec, PicturesSpec
)
from learners.experiment.context import Log, RunContext, StageTimer
from learners.experiment.figures import (
    Curve, RANK_COLOURS, plot_feature_pictures, plot_grouped, plot_learning_curves, plot_matrix,
    plot_success_histogram
)
from learners.experiment.findings import (
    EVERY_OBJECT_AT_K, FIRST_TRY_MARGIN, FIRST_TRY_MEAN, GENERATED_FIRST_TRY, TRIAL_BUDGET, WALL_BUDGET_S,
    add_findings, deviations, headline_targets, paper_observations, targets
)
from learners.experiment.markdown import METHOD_LABELS, fmt, method_label, score_table_markdown
from learners.experiment.pictures import (
    PeakStatistics, PicturePanel, PicturesResult, compute_pictures, feature_map, peak_statistics
)
from learners.experiment.provenance import (
    PACKAGES, data_key, grasp_env_fingerprint, machine, versions
)
from learners.experiment.records import (
    ContinualResult, MethodResult, Observation, ScoreTable, Target, continual_result
)
from learners.experiment.report import (
    build_markdown, findings_markdown, header_markdown, headline, headline_markdown, make_figures,
    per_object_markdown, provenance_markdown, training_markdown, write_report
)
from learners.experiment.results import (
    MachineRecord, RunResults, from_json, read_results, to_json, write_results
)
from learners.experiment.run import (
    load_compared_runs, rebuild_report, run_experiment, with_comparison
)
from learners.experiment.run_comparison import (
    COMPARED_NETWORKS, COMPARED_POLICIES, ComparedRun, ComparedScore, Comparison, ComparisonColumn, ComparisonRow,
    compare_runs, comparison_markdown, comparison_rows, pooled_interval
)
from learners.experiment.stages.arm_check import ArmCheckMethod, ArmCheckResult, arm_check_markdown
from learners.experiment.stages.clutter import (
    CLEARING_TARGETS, PUBLISHED_CLEARING, ROUND_ENDS, ClearingFamily, ClearingPicture, ClutterResult,
    clearing_targets, clutter_markdown
)
from learners.experiment.stages.data import (
    ClutterStore, DataResult, HeldOutResult, data_markdown, ensure_clutter_data, ensure_data
)
from learners.experiment.stages.feature_pictures import pictures_markdown
from learners.experiment.stages.feature_sources import (
    SOURCE_LABELS, CurvePoint, FeatureSourcesResult, feature_source_curves, feature_source_targets,
    feature_sources_markdown
)
from learners.experiment.stages.generated import GeneratedResult, generated_markdown
from learners.experiment.stages.strategies import continual_markdown, strategy_targets

__all__ = [
    "ArmCheckMethod", "ArmCheckResult", "BASELINES", "CLEARING_BASELINES", "CLEARING_TARGETS", "CLUTTER_LAYOUTS",
    "COMPARED_NETWORKS", "COMPARED_POLICIES", "ClearingFamily", "ClearingPicture", "ClutterResult", "ClutterSpec",
    "ClutterStore", "ComparedRun", "ComparedScore", "Comparison", "ComparisonColumn", "ComparisonRow",
    "ContinualResult", "Curve", "CurvePoint", "DataResult", "DataSpec", "EVERY_OBJECT_AT_K", "EvaluationSpec",
    "ExperimentConfig", "FEATURE_SOURCES", "FIRST_TRY_MARGIN", "FIRST_TRY_MEAN", "FeatureSourcesResult",
    "FeatureSourcesSpec", "GENERATED_FIRST_TRY", "GeneratedResult", "GeneratedSpec", "HeldOutResult", "Log",
    "METHOD_LABELS", "MachineRecord", "MethodResult", "Observation", "PACKAGES", "PUBLISHED_CLEARING",
    "PeakStatistics", "PicturePanel", "PicturesResult", "PicturesSpec", "RANK_COLOURS", "ROUND_ENDS", "RunContext",
    "RunResults", "SOURCE_LABELS", "STRATEGIES", "ScoreTable", "StageTimer", "TRIAL_BUDGET", "Target",
    "WALL_BUDGET_S", "add_findings", "arm_check_markdown", "build_markdown", "clearing_targets", "clutter_markdown",
    "compare_runs", "comparison_markdown", "comparison_rows", "compute_pictures", "continual_markdown",
    "continual_result", "data_key", "data_markdown", "deviations", "ensure_clutter_data", "ensure_data",
    "feature_map", "feature_source_curves", "feature_source_targets", "feature_sources_markdown",
    "findings_markdown", "fmt", "from_json", "generated_markdown", "grasp_env_fingerprint", "header_markdown",
    "headline", "headline_markdown", "headline_targets", "load_compared_runs", "machine", "make_figures",
    "method_label", "paper_observations", "peak_statistics", "per_object_markdown", "pictures_markdown",
    "plot_feature_pictures", "plot_grouped", "plot_learning_curves", "plot_matrix", "plot_success_histogram",
    "pooled_interval", "provenance_markdown", "read_results", "rebuild_report", "run_experiment",
    "score_table_markdown", "strategy_targets", "targets", "to_json", "training_markdown", "versions",
    "with_comparison", "write_report", "write_results"
]
