"""Benchmark of the worker pool (grasp_env.collection.workers), robot="gripper", the quasi-random policy:

- the same collection (``--trials`` trials of ``--object``) side by side in one run on the local backend with 1
  and 2 workers and on the ray backend with 2 workers on a local Ray cluster of 2 CPUs (started here), in
  ``--rounds`` rounds of rotating order; the figures are medians over the rounds of the ratios within a round;
- per configuration: trials/s (wall), trials per CPU second of a worker (which the other programs on a shared
  machine do not inflate as they do wall time), the driver's time (submitting, taking results in, storing them;
  not waiting) and its CPU time per scene, all CPU (workers, driver, Ray's own processes) per trial; the load
  average before and after; whether every run wrote the same scenes and trials;
- the driver's ceiling: scenes/s stored when the workers outrun it (``SyntheticSceneJob``: the same 128 x 128
  scene of ``--trials-per-scene`` trials, no simulation) on each backend, with 4 results in flight (2 workers) and
  with 32 (as from 16 workers: what arrives together is stored with one fsync), and the driver's own time per
  scene; ``d`` = 1 / that rate with 32 in flight (the driver and the transport of results to it);
- the scaling model: a worker does ``r`` trials per CPU second, a scene of ``s`` trials costs the driver ``d``
  seconds, so one driver feeds ``W_max = s / (r d)`` workers; W workers give ``min(W r, s / d)`` trials/s, and
  1M trials on N nodes of k cores (one core for the driver) take ``1e6 / min((N k - 1) r, s / d)`` seconds.

    python scripts/bench/bench_workers.py                              # 1000 trials, 2 rounds (a few minutes)
    python scripts/bench/bench_workers.py --trials 300 --rounds 1      # a quick look

Times are wall-clock, worker start-up and file writing included (Ray's own start-up, once, is not). Files go to
--out-dir (replaced).
"""

from __future__ import annotations

import argparse
import os
import pickle
import shutil
import statistics
import time
from pathlib import Path

from grasp_env.cli import require_at_least, run_script
from grasp_env.collection.collector import CollectionSpec, collect
from grasp_env.collection.pool import DEFAULT_DEPTH, drive
from grasp_env.collection.workers import open_pool
from grasp_env.store import CollectionWriter, GraspDataset, parts_dir, scene_records_equal, trial_tables_equal
from grasp_env.testing import SyntheticSceneJob

TARGET_LOCAL_SPEEDUP = 1.8
TARGET_RAY_VS_LOCAL = 0.85
#: Items queued per synthetic worker of the driver ceiling's second measure: 2 x 16 in flight, as 16 workers have.
CEILING_DEPTH = 16
CONFIGS = (("local", 1), ("local", 2), ("ray", 2))


def fresh(path: Path) -> Path:
    """``path`` with any earlier file and journal removed."""
    path.unlink(missing_ok=True)
    shutil.rmtree(parts_dir(path), ignore_errors=True)
    return path


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def ray_daemons_cpu_s() -> float:
    """CPU seconds used so far by Ray's own processes below this one (GCS, raylet, agents, monitors; not the
    worker processes that run actors), from /proc."""
    parents, cpu = {}, {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                command = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        parents[int(entry)] = int(fields[1])
        if "default_worker.py" not in command and not command.startswith(("ray::RayEnvWorker", "ray::IDLE")):
            cpu[int(entry)] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    below, frontier = set(), {os.getpid()}
    while frontier:
        frontier = {pid for pid, parent in parents.items() if parent in frontier} - below
        below |= frontier
    return sum(cpu.get(pid, 0.0) for pid in below)


def timed_collect(path: Path, backend: str, workers: int, args: argparse.Namespace) -> dict:
    """A fresh collection; its summary with the wall time (``wall_s``) of the whole call and the CPU seconds
    of Ray's own processes meanwhile (``ray_daemons_cpu_s``)."""
    spec = CollectionSpec(
        trials_per_object=args.trials,
        trials_per_scene=args.trials_per_scene,
        seed=args.seed,
        image_size=args.image_size,
        workers=workers,
        backend=backend,
    )
    start, daemons = time.perf_counter(), ray_daemons_cpu_s()
    summary = collect(fresh(path), [args.object], spec, progress=False).summary
    return {**summary, "wall_s": time.perf_counter() - start, "ray_daemons_cpu_s": ray_daemons_cpu_s() - daemons}


def same_content(a: Path, b: Path) -> bool:
    with GraspDataset(a) as x, GraspDataset(b) as y:
        return (
            x.num_scenes == y.num_scenes
            and trial_tables_equal(x.trials(), y.trials())
            and all(scene_records_equal(x.scene(i), y.scene(i)) for i in range(x.num_scenes))
        )


def driver_ceiling(path: Path, backend: str, workers: int, depth: int, scenes: int, args: argparse.Namespace) -> dict:
    """Scenes/s the driver stores (journal, fsync, snapshots) with workers that only make synthetic scenes, each
    with ``depth`` items queued (the results that can arrive together, as from ``workers x depth / 2`` workers
    of the default depth)."""
    job = SyntheticSceneJob(args.image_size, args.image_size, args.trials_per_scene)
    attrs = {
        "env_id": "synthetic",
        "env_kwargs": {},
        "renderer": "none",
        "image_height": args.image_size,
        "image_width": args.image_size,
    }
    pending = iter(range(scenes))

    def next_item():
        i = next(pending, None)
        return None if i is None else (i, i, f"synthetic scene {i}")

    unwritten: list = []
    with (
        CollectionWriter(fresh(path), attrs, {"benchmark": "driver ceiling"}) as writer,
        open_pool(workers, backend, depth=depth) as pool,
    ):

        def write() -> None:  # as the collector does: what arrived together, with one fsync
            writer.add_scenes(unwritten)
            unwritten.clear()

        stats = drive(pool, job, next_item, lambda i, result: unwritten.append((i, *result)), write)
    return {"scenes_per_s": scenes / stats.wall_s, **stats.to_dict()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--object", default="bar")
    parser.add_argument("--trials", type=int, default=1000, help="trials of each collection")
    parser.add_argument("--trials-per-scene", type=int, default=10)
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=2, help="rounds of the three configurations")
    parser.add_argument("--ceiling-scenes", type=int, default=400, help="synthetic scenes of the driver ceiling")
    parser.add_argument("--cores-per-node", type=int, default=16, help="k of the 1M-trial projection")
    parser.add_argument("--out-dir", type=Path, default=Path("runs/bench_workers"))
    args = parser.parse_args()
    require_at_least(
        1,
        trials=args.trials,
        trials_per_scene=args.trials_per_scene,
        image_size=args.image_size,
        rounds=args.rounds,
        ceiling_scenes=args.ceiling_scenes,
        cores_per_node=args.cores_per_node,
    )
    args.out_dir.mkdir(parents=True, exist_ok=True)

    import ray

    print(
        f"robot=gripper, {args.image_size}x{args.image_size} images, {args.trials} trials of {args.object}, "
        f"{args.trials_per_scene} trials per scene, seed {args.seed}; before: {load()}"
    )
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)  # a new local 2-CPU cluster
    try:
        runs: dict[tuple[str, int], list[dict]] = {config: [] for config in CONFIGS}
        for round_ in range(args.rounds):
            order = CONFIGS[round_ % len(CONFIGS) :] + CONFIGS[: round_ % len(CONFIGS)]
            for backend, workers in order:
                summary = timed_collect(args.out_dir / f"{backend}_{workers}.h5", backend, workers, args)
                runs[(backend, workers)].append(summary)
                print(
                    f"  round {round_ + 1}: {backend} x{workers}: {summary['wall_s']:.1f} s "
                    f"({args.trials / summary['wall_s']:.1f} trials/s)",
                    flush=True,
                )
            files = [args.out_dir / f"{b}_{w}.h5" for b, w in CONFIGS]
            assert all(same_content(files[0], f) for f in files[1:]), "the backends wrote different data"
        print("every run wrote the same scenes and trials: yes")
        ceilings = {
            (backend, depth): driver_ceiling(
                args.out_dir / f"ceiling_{backend}.h5", backend, 2, depth, args.ceiling_scenes, args
            )
            for backend in ("local", "ray")
            for depth in (DEFAULT_DEPTH, CEILING_DEPTH)
        }
    finally:
        ray.shutdown()
    after = load()

    print(
        f"\n{'configuration':<14} {'trials/s':>9} {'per worker, CPU':>16} {'driver time/scene':>18} "
        f"{'driver CPU/scene':>17} {'all CPU/trial':>14}"
    )
    cpu_rate: dict[tuple[str, int], float] = {}
    for config, summaries in runs.items():
        rate = statistics.median(args.trials / s["wall_s"] for s in summaries)
        pool = [s["pool"] for s in summaries]
        cpu_rate[config] = statistics.median(s["new_trials"] / p["worker_cpu_s"] for s, p in zip(summaries, pool))
        busy = statistics.median(p["driver_s_per_item"] for p in pool) * 1000
        cpu = statistics.median(p["driver_cpu_s_per_item"] for p in pool) * 1000
        # workers, driver and Ray's own processes, per trial
        total = (
            statistics.median(
                (p["worker_cpu_s"] + p["driver_cpu_s"] + s["ray_daemons_cpu_s"]) / s["new_trials"]
                for s, p in zip(summaries, pool)
            )
            * 1000
        )
        print(
            f"{config[0] + ' x' + str(config[1]):<14} {rate:>9.1f} {cpu_rate[config]:>11.1f} tr/s {busy:>15.2f} ms "
            f"{cpu:>14.2f} ms {total:>11.2f} ms"
        )
    daemons = statistics.median(s["ray_daemons_cpu_s"] / s["new_trials"] for s in runs[("ray", 2)]) * 1000
    print(
        f"Ray's own processes: {daemons:.2f} ms CPU per trial; per-worker CPU rate, 2 workers over 1 (local): "
        f"{cpu_rate[('local', 2)] / cpu_rate[('local', 1)]:.2f}; ray over local (2 workers): "
        f"{cpu_rate[('ray', 2)] / cpu_rate[('local', 2)]:.2f} (1.00: no cost per trial added)"
    )
    speedups = [a["wall_s"] / b["wall_s"] for a, b in zip(runs[("local", 1)], runs[("local", 2)])]
    ray_vs_local = [a["wall_s"] / b["wall_s"] for a, b in zip(runs[("local", 2)], runs[("ray", 2)])]
    speedup, versus = statistics.median(speedups), statistics.median(ray_vs_local)
    print(
        f"local, 2 workers over 1: {speedup:.2f}x (rounds: {', '.join(f'{x:.2f}' for x in speedups)})  "
        f"[target >= {TARGET_LOCAL_SPEEDUP}x: {'ok' if speedup >= TARGET_LOCAL_SPEEDUP else 'MISSED'}]"
    )
    print(
        f"ray over local, 2 workers: {versus:.2f} of the local trials/s (rounds: "
        f"{', '.join(f'{x:.2f}' for x in ray_vs_local)})  [target >= {TARGET_RAY_VS_LOCAL}: "
        f"{'ok' if versus >= TARGET_RAY_VS_LOCAL else 'MISSED'}]"
    )
    print(f"after: {after}")

    scene = SyntheticSceneJob(args.image_size, args.image_size, args.trials_per_scene)(None, 0)
    scene_bytes = len(pickle.dumps(scene, protocol=pickle.HIGHEST_PROTOCOL))
    print(
        f"\ndriver ceiling, 2 workers of synthetic {args.image_size}x{args.image_size} scenes "
        f"({scene_bytes / 1e3:.0f} kB each):"
    )
    for (backend, depth), c in ceilings.items():
        print(
            f"  {backend:<5} {2 * depth:>2} in flight: {c['scenes_per_s']:.0f} scenes/s stored; the driver's time "
            f"d = {c['driver_s_per_item'] * 1000:.2f} ms per scene (CPU {c['driver_cpu_s_per_item'] * 1000:.2f} ms)"
        )

    r = statistics.median(s["new_trials"] / s["pool"]["worker_cpu_s"] for s in runs[("local", 1)])
    s_ = args.trials_per_scene
    print(
        f"\nscaling model: r = {r:.1f} trials per worker CPU second (local x1), s = {s_} trials per scene, "
        f"d = 1 / the scenes/s stored with {2 * CEILING_DEPTH} in flight (the driver and the transport of results)"
    )
    k = args.cores_per_node
    for backend in ("local", "ray"):
        d = 1 / ceilings[(backend, CEILING_DEPTH)]["scenes_per_s"]
        w_max = s_ / (r * d)
        print(
            f"  {backend}: d = {d * 1000:.2f} ms -> one driver feeds W_max = s / (r d) = {w_max:.0f} workers, "
            f"at most {s_ / d:.0f} trials/s ({scene_bytes / d / 1e6:.1f} MB/s of results)"
        )
        cells = []
        for nodes in (1, 2, 4, 8, 16):
            workers = nodes * k - 1
            throughput = min(workers * r, s_ / d)
            cells.append(
                f"N={nodes}: {1e6 / throughput / 60:.1f} min" + (" (driver-bound)" if workers * r > s_ / d else "")
            )
        print(f"    1M trials on N nodes of {k} cores: " + "; ".join(cells))


if __name__ == "__main__":
    run_script(main)
