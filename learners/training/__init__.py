"""Training GraspNet: baseline, transfer and continual tasks (train), the checks a run makes before it writes
anything (checks), teaching a trained network new objects (teach) and a network as an exploring collector policy
(policy).
"""

from learners.training.checks import (
    DEFAULT_OUTPUT_ROOT, OutputDirError, StoreCounts, TRAINING_OUTPUTS, TrainingDataError, check_task_data,
    claim_output_dir, data_image_size, read_store_counts, remove_outputs, store_env_kwargs
)
from learners.training.policy import (
    JITTERS, NetworkPolicy
)
from learners.training.teach import (
    STORE, TEACH_OUTPUTS, TeachError, TeachResult, TeachSpec, before_after_table, checkpoint_objects,
    checkpoint_robot, claim_teach_dir, old_object_entries, proposal_note, recorded_env_kwargs,
    recorded_object_entries, teach, teaching_config, teaching_objects, user_entries, write_results
)
from learners.training.train import (
    DEFAULT_EPOCHS, DataConfig, EWCConfig, INHERITED_DATA_KEYS, LOG_FIELDS, MODES, PIPELINE_TRAINING,
    ReplayConfig, SequenceConfig, TaskSpec, TrainConfig, TrainingLogger, check_sequence_data,
    checkpoint_settings, confidence_metrics, consolidate, data_paths, evaluate, history_table,
    load_training_state, recorded_task_scenes, replay_buffer, resolve_device, roc_auc, run_sequence, set_mode,
    single_task_values, task_loss_fn, task_paths, train_task
)

__all__ = [
    "DEFAULT_EPOCHS", "DEFAULT_OUTPUT_ROOT", "DataConfig", "EWCConfig", "INHERITED_DATA_KEYS", "JITTERS",
    "LOG_FIELDS", "MODES", "NetworkPolicy", "OutputDirError", "PIPELINE_TRAINING", "ReplayConfig", "STORE",
    "SequenceConfig", "StoreCounts", "TEACH_OUTPUTS", "TRAINING_OUTPUTS", "TaskSpec", "TeachError",
    "TeachResult", "TeachSpec", "TrainConfig", "TrainingDataError", "TrainingLogger", "before_after_table",
    "check_sequence_data", "check_task_data", "checkpoint_objects", "checkpoint_robot", "checkpoint_settings",
    "claim_output_dir", "claim_teach_dir", "confidence_metrics", "consolidate", "data_image_size", "data_paths",
    "evaluate", "history_table", "load_training_state", "old_object_entries", "proposal_note",
    "read_store_counts", "recorded_env_kwargs", "recorded_object_entries", "recorded_task_scenes",
    "remove_outputs", "replay_buffer", "resolve_device", "roc_auc", "run_sequence", "set_mode",
    "single_task_values", "store_env_kwargs", "task_loss_fn", "task_paths", "teach", "teaching_config",
    "teaching_objects", "train_task", "user_entries", "write_results"
]
