"""The grasp store: HDF5 files of scenes (images, camera, object, replay seed) and their grasp trials.

One module per job (schema, attrs, atomic, write, reader, tools, collection_writer, summary, export); this package
re-exports their public names (``from grasp_env.store import X``). Random records for tests of code that reads the
store: :mod:`grasp_env.testing`. What each module holds: docs/design/store.md.
"""

from grasp_env.store.attrs import default_attrs, identity
from grasp_env.store.collection_writer import CollectionWriter, JournalStatus, journal_status, parts_dir
from grasp_env.store.reader import GraspDataset
from grasp_env.store.schema import (
    IMAGE_FIELDS,
    KNOWN_FAILURE_REASONS,
    REQUIRED_ATTRS,
    RESERVED_ATTRS,
    SCENE_EXTRA_SPEC,
    SCENE_SPEC,
    SCHEMA,
    SCHEMA_VERSION,
    TRIAL_SPEC,
    VOLATILE_ATTRS,
    CollectionMismatchError,
    DatasetError,
    SceneRecord,
    TrialTable,
    canonical_json,
    scene_records_equal,
    trial_tables_equal,
)
from grasp_env.store.summary import collection_state, format_success_comparison, format_summary, summarize
from grasp_env.store.tools import merge_datasets, select_objects, split_dataset
from grasp_env.store.write import DEFAULT_COMPRESSION, write_dataset

__all__ = [
    "DEFAULT_COMPRESSION",
    "IMAGE_FIELDS",
    "KNOWN_FAILURE_REASONS",
    "REQUIRED_ATTRS",
    "RESERVED_ATTRS",
    "SCENE_EXTRA_SPEC",
    "SCENE_SPEC",
    "SCHEMA",
    "SCHEMA_VERSION",
    "TRIAL_SPEC",
    "VOLATILE_ATTRS",
    "CollectionMismatchError",
    "CollectionWriter",
    "DatasetError",
    "GraspDataset",
    "JournalStatus",
    "SceneRecord",
    "TrialTable",
    "canonical_json",
    "collection_state",
    "default_attrs",
    "format_success_comparison",
    "format_summary",
    "identity",
    "journal_status",
    "merge_datasets",
    "parts_dir",
    "scene_records_equal",
    "select_objects",
    "split_dataset",
    "summarize",
    "trial_tables_equal",
    "write_dataset",
]
