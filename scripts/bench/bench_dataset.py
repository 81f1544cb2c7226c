"""Benchmark of the dataset store: bytes on disk per 1000 trials and write/read speed per compression.

    python scripts/bench/bench_dataset.py [--scenes 100] [--trials-per-scene 10] [--size 128] [--images render|random]
                                    [--from EXISTING.h5]

``--images render`` draws plausible scenes with pybullet's TinyRenderer (a table plane and one primitive
object seen from above), ``random`` uses uniform noise (incompressible: an upper bound), ``--from`` re-encodes
the scenes of an existing dataset. Also times the CollectionWriter: a journaled add_scene (fsync) and a
full rewrite of the file.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from grasp_env.cli import require_at_least, run_script
from grasp_env.store import CollectionWriter, GraspDataset, SceneRecord, TrialTable, write_dataset
from grasp_env.testing import random_scene_record


def rendered_scenes(num: int, size: int, trials_per_scene: int, seed: int) -> list[tuple[SceneRecord, TrialTable]]:
    """Scenes rendered with pybullet TinyRenderer: random trials, realistic images."""
    import pybullet as pb
    import pybullet_data
    from pybullet_utils.bullet_client import BulletClient

    client = BulletClient(connection_mode=pb.DIRECT)
    client.setAdditionalSearchPath(pybullet_data.getDataPath())
    client.loadURDF("plane.urdf")
    rng = np.random.default_rng(seed)
    near, far, fov = 0.1, 2.0, 50.0
    view = client.computeViewMatrix([0, 0, 0.7], [0, 0, 0], [0, 1, 0])
    proj = client.computeProjectionMatrixFOV(fov, 1.0, near, far)
    out = []
    for i in range(num):
        half = rng.uniform(0.02, 0.06, 3)
        kind = rng.integers(2)
        colour = [*rng.uniform(0.2, 1.0, 3), 1.0]
        if kind == 0:
            vis = client.createVisualShape(pb.GEOM_BOX, halfExtents=half.tolist(), rgbaColor=colour)
        else:
            vis = client.createVisualShape(pb.GEOM_CYLINDER, radius=half[0], length=2 * half[2], rgbaColor=colour)
        pos = [*rng.uniform(-0.05, 0.05, 2), half[2]]
        quat = client.getQuaternionFromEuler([0, 0, rng.uniform(-np.pi, np.pi)])
        body = client.createMultiBody(baseMass=0, baseVisualShapeIndex=vis, basePosition=pos, baseOrientation=quat)
        _, _, rgba, zbuf, seg = client.getCameraImage(size, size, view, proj, renderer=pb.ER_TINY_RENDERER)
        client.removeBody(body)
        zbuf = np.asarray(zbuf, dtype=np.float64).reshape(size, size)
        depth = (far * near / (far - (far - near) * zbuf)).astype(np.float32)
        record, trials = random_scene_record(rng, i, size, size, trials_per_scene)
        out.append(
            (
                SceneRecord(
                    rgb=np.asarray(rgba, np.uint8).reshape(size, size, 4)[..., :3].copy(),
                    depth=depth,
                    mask=(np.asarray(seg).reshape(size, size) == body).astype(np.uint8),
                    intrinsics=record.intrinsics,
                    extrinsics=record.extrinsics,
                    object_name="box",
                    object_pose=np.array([*pos, *quat]),
                    seed=record.seed,
                    scene=record.scene,
                ),
                trials,
            )
        )
    client.disconnect()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--trials-per-scene", type=int, default=10)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--images", choices=("render", "random"), default="render")
    parser.add_argument("--from", dest="source", type=Path, default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    require_at_least(1, scenes=args.scenes, trials_per_scene=args.trials_per_scene, size=args.size)

    if args.source is not None:
        with GraspDataset(args.source) as ds:
            data = list(ds.iter_scenes())
            attrs = {k: ds.attrs[k] for k in ("env_id", "env_kwargs", "renderer")}
        label = str(args.source)
    else:
        if args.images == "render":
            data = rendered_scenes(args.scenes, args.size, args.trials_per_scene, args.seed)
        else:
            rng = np.random.default_rng(args.seed)
            data = [
                random_scene_record(rng, i, args.size, args.size, args.trials_per_scene) for i in range(args.scenes)
            ]
        attrs = {"env_id": "bench", "env_kwargs": {}, "renderer": args.images}
        label = f"{args.images} {args.size}x{args.size}"
    scenes = [s for s, _ in data]
    trials = TrialTable.concat([t.with_scene_index(i) for i, (_, t) in enumerate(data)])
    raw = sum(s.rgb.nbytes + s.depth.nbytes + s.mask.nbytes for s in scenes)
    print(
        f"{label}: {len(scenes)} scenes, {len(trials)} trials, raw images {raw / len(trials) * 1000 / 1e6:.2f} "
        "MB per 1000 trials"
    )
    print(f"{'compression':>12} {'MB/1000 trials':>15} {'write s':>8} {'read s':>7} {'write MB/s raw':>15}")
    with tempfile.TemporaryDirectory() as tmp:
        for compression in (("gzip", 1), ("gzip", 4), ("gzip", 6), ("lzf", None)):
            path = Path(tmp) / f"{compression[0]}{compression[1] or ''}.h5"
            start = time.perf_counter()
            write_dataset(path, scenes, trials, attrs, compression=compression)
            write_s = time.perf_counter() - start
            start = time.perf_counter()
            with GraspDataset(path) as ds:
                for _ in ds.iter_scenes():
                    pass
            read_s = time.perf_counter() - start
            per_1000 = path.stat().st_size / len(trials) * 1000
            name = f"{compression[0]}{'-' + str(compression[1]) if compression[1] else ''}"
            print(f"{name:>12} {per_1000 / 1e6:15.3f} {write_s:8.3f} {read_s:7.3f} {raw / write_s / 1e6:15.1f}")

        path = Path(tmp) / "collection.h5"
        collection_attrs = {**attrs, "image_height": scenes[0].image_size[0], "image_width": scenes[0].image_size[1]}
        writer = CollectionWriter(path, collection_attrs, {"bench": True}, snapshot_interval_s=1e9)
        start = time.perf_counter()
        for i, (scene, table) in enumerate(data):
            writer.add_scene(i, scene, table.with_scene_index(i))
        add_s = (time.perf_counter() - start) / len(data)
        start = time.perf_counter()
        writer.flush()
        snapshot_s = time.perf_counter() - start
        start = time.perf_counter()
        writer.flush()  # now from the file alone (decompress + recompress)
        rewrite_s = time.perf_counter() - start
        writer.finalize()
        print(
            f"CollectionWriter: add_scene (journal + fsync) {add_s * 1e3:.1f} ms/scene; rewrite of {len(data)} "
            f"scenes from the journal {snapshot_s:.2f} s, from the file {rewrite_s:.2f} s"
        )


if __name__ == "__main__":
    run_script(main)
