"""Exports of a store file to the dataset formats other tools load; one grasp trial is one one-step episode.

- :mod:`~grasp_env.store.export.to_lerobot`: LeRobotDataset (needs the ``lerobot`` extra, which needs its own
  torch: see the README's "Exporting the data").
- :mod:`~grasp_env.store.export.to_minari`: Minari, Farama's dataset standard for Gymnasium (``minari`` extra).
- :mod:`~grasp_env.store.export.records`: what both share.

Neither library (nor torch) is imported before its export runs, so ``import grasp_env`` stays free of them.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from grasp_env.store.export.records import ExportError, MissingExtraError
from grasp_env.validate import check_choice

EXPORT_FORMATS = ("lerobot", "minari")


def export_dataset(store: str | os.PathLike, fmt: str, out: str | os.PathLike, **options: Any) -> Path:
    """Export the store file ``store`` to ``fmt`` (one of :data:`EXPORT_FORMATS`) in the new directory ``out``.

    ``options`` go to the format's exporter (:func:`~grasp_env.store.export.to_lerobot.export_lerobot`,
    :func:`~grasp_env.store.export.to_minari.export_minari`). Returns ``out``."""
    check_choice("format", fmt, EXPORT_FORMATS, error=ExportError)
    if fmt == "lerobot":
        from grasp_env.store.export.to_lerobot import export_lerobot

        return export_lerobot(store, out, **options)
    from grasp_env.store.export.to_minari import export_minari

    return export_minari(store, out, **options)


__all__ = ["EXPORT_FORMATS", "ExportError", "MissingExtraError", "export_dataset"]
