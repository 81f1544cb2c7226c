"""The grasp store: HDF5 files of scenes (images, camera, object, replay seed) and their grasp trials.

One module per job; this package re-exports their public names (``from grasp_env.store import X``).

- :mod:`~grasp_env.store.schema`: the layout of a file (schema version 1), :class:`SceneRecord` and
  :class:`TrialTable` (a file's rows in memory, checked on construction), :class:`DatasetError`. Numpy only.
- :mod:`~grasp_env.store.attrs`: file attributes and provenance (versions, commit, creation time, sources).
- :mod:`~grasp_env.store.atomic`: atomic, durable file replacement.
- :mod:`~grasp_env.store.write`: :func:`write_dataset`, a complete file written atomically.
- :mod:`~grasp_env.store.reader`: :class:`GraspDataset`, the validating reader.
- :mod:`~grasp_env.store.tools`: :func:`merge_datasets`, :func:`select_objects`, :func:`split_dataset`.
- :mod:`~grasp_env.store.collection_writer`: :class:`CollectionWriter`, the crash-safe journalled writer
  of a collection run.
- :mod:`~grasp_env.store.summary`: :func:`summarize` and :func:`format_summary`.

Random records for tests of code that reads the store: :mod:`grasp_env.testing`.
"""

from grasp_env.store.attrs import default_attrs, identity
from grasp_env.store.collection_writer import CollectionWriter, parts_dir
from grasp_env.store.reader import GraspDataset
from grasp_env.store.schema import (IMAGE_FIELDS, KNOWN_FAILURE_REASONS, REQUIRED_ATTRS, RESERVED_ATTRS,
                                    SCENE_EXTRA_SPEC, SCENE_SPEC, SCHEMA, SCHEMA_VERSION, TRIAL_SPEC, VOLATILE_ATTRS,
                                    CollectionMismatchError, DatasetError, SceneRecord, TrialTable, canonical_json,
                                    scene_records_equal, trial_tables_equal)
from grasp_env.store.summary import format_success_comparison, format_summary, summarize
from grasp_env.store.tools import merge_datasets, select_objects, split_dataset
from grasp_env.store.write import DEFAULT_COMPRESSION, write_dataset

__all__ = [
    "CollectionMismatchError", "CollectionWriter", "DEFAULT_COMPRESSION", "DatasetError", "GraspDataset",
    "IMAGE_FIELDS", "KNOWN_FAILURE_REASONS", "REQUIRED_ATTRS", "RESERVED_ATTRS", "SCENE_EXTRA_SPEC", "SCENE_SPEC",
    "SCHEMA", "SCHEMA_VERSION", "SceneRecord", "TRIAL_SPEC", "TrialTable", "VOLATILE_ATTRS", "canonical_json",
    "default_attrs", "format_success_comparison", "format_summary", "identity", "merge_datasets", "parts_dir",
    "scene_records_equal", "select_objects", "split_dataset", "summarize", "trial_tables_equal", "write_dataset",
]
