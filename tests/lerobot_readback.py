"""Run by the LeRobot export test under .venv-lerobot: load an export with lerobot's LeRobotDataset and write
every frame's values to an .npz, for the test to compare with the store.

    .venv-lerobot/bin/python tests/lerobot_readback.py EXPORT_DIR REPO_ID OUT.npz
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

#: Features that LeRobotDataset hands out as float32 tensors but stores as float64: read from the parquet columns.
FLOAT64 = ("grasp.pose", "object.pose", "camera.intrinsics", "camera.extrinsics")
IMAGES = ("observation.images.rgb", "observation.images.depth", "observation.images.mask")


def main(root: str, repo_id: str, out: str) -> None:
    dataset = LeRobotDataset(repo_id, root=root)
    columns = dataset.hf_dataset.with_format(None)
    values: dict[str, list] = {}
    for i in range(len(dataset)):
        frame = dataset[i]
        for key, value in frame.items():
            if key in IMAGES:  # float32 in [0, 1], channel-first
                value = (value * 255).round().to(torch.uint8).permute(1, 2, 0).numpy()
            elif key in FLOAT64:
                value = np.asarray(columns[i][key], dtype=np.float64)
            elif isinstance(value, torch.Tensor):
                value = value.numpy()
            values.setdefault(key, []).append(value)
    arrays = {key: np.stack(v) if not isinstance(v[0], str) else np.array(v) for key, v in values.items()}
    arrays["num_episodes"] = np.array(dataset.num_episodes)
    np.savez(out, **arrays)


if __name__ == "__main__":
    main(*sys.argv[1:4])
