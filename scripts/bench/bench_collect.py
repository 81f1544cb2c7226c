"""Benchmark of the collector, robot="gripper", against its targets (docs/design/benchmarks.md):

- 1000 trials of one object with 1 and 2 workers, and the speed-up; the CPU time of those trials in
  this process (workers=0), which other programs on the machine do not inflate as they do wall time;
- the paper's full data, 11 objects x 1000 trials on 2 workers: projected from the one-object run, and
  measured (one run over all objects, which also gives the next two figures);
- bytes on disk per 1000 trials;
- the quasi-random success ratio per object.

``--baseline DIR`` first measures the collection rate per worker (one process, workers=0, trials per CPU
second of that process) for this grasp_env and for the one in DIR (e.g. main exported with
``git archive main | tar -x -C DIR``), alternating the two in fresh processes, on --object and on all
objects, and prints them side by side with their ratio.

    python scripts/bench/bench_collect.py                         # the full sizes (a few minutes)
    python scripts/bench/bench_collect.py --trials 200 --no-full  # a quick look
    python scripts/bench/bench_collect.py --baseline runs/physics/main_code --baseline-only

Times are wall-clock, worker start-up and file writing included. Files go to --out-dir (replaced).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from grasp_env.cli import require_at_least, run_script
from grasp_env.collection.collector import CollectionSpec, collect
from grasp_env.objects import object_names
from grasp_env.store import parts_dir

TARGET_ONE_OBJECT_S = 30.0
TARGET_SPEEDUP = 1.7
TARGET_FULL_S = 360.0
TARGET_RATIO = (0.03, 0.60)
TARGET_PER_WORKER = 150.0  # trials per CPU second of one worker


def fresh(path: Path) -> Path:
    """``path`` with any earlier file and journal removed."""
    path.unlink(missing_ok=True)
    shutil.rmtree(parts_dir(path), ignore_errors=True)
    return path


def timed_collect(
    path: Path, objects: list[str] | str, trials: int, workers: int, args: argparse.Namespace
) -> tuple[float, dict]:
    """Wall time of a fresh collection, and its summary (``cpu_s``: this process's CPU time, added)."""
    start, cpu_start = time.perf_counter(), time.process_time()
    spec = CollectionSpec(
        trials_per_object=trials,
        trials_per_scene=args.trials_per_scene,
        seed=args.seed,
        image_size=args.image_size,
        workers=workers,
    )
    result = collect(fresh(path), objects, spec, progress=args.progress)
    wall = time.perf_counter() - start
    return wall, {**result.summary, "cpu_s": time.process_time() - cpu_start, "wall_s": wall}


def verdict(ok: bool) -> str:
    return "ok" if ok else "MISSED"


def rate_in_fresh_process(grasp_env_dir: Path | None, objects: str, trials: int, args: argparse.Namespace) -> dict:
    """A workers=0 collection in a fresh process with the grasp_env in ``grasp_env_dir`` (None: this one):
    its trials, wall and CPU seconds."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    if grasp_env_dir is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(grasp_env_dir.resolve()), env.get("PYTHONPATH", "")])
    label = "baseline" if grasp_env_dir is not None else "this"
    command = [
        sys.executable,
        __file__,
        "--measure",
        objects,
        "--trials",
        str(trials),
        "--trials-per-scene",
        str(args.trials_per_scene),
        "--image-size",
        str(args.image_size),
        "--seed",
        str(args.seed),
        "--out-dir",
        str(args.out_dir / label),
    ]
    result = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])


def compare_with_baseline(args: argparse.Namespace) -> None:
    """Per-worker collection rates of this grasp_env and the baseline's, side by side."""
    print(f"collection rate per worker (workers=0, trials per CPU second), this grasp_env vs {args.baseline}:")
    for objects, trials in ((args.object, args.trials), ("all", args.baseline_trials_per_object)):
        new = rate_in_fresh_process(None, objects, trials, args)
        old = rate_in_fresh_process(args.baseline, objects, trials, args)
        new_rate, old_rate = new["trials"] / new["cpu_s"], old["trials"] / old["cpu_s"]
        print(
            f"  {objects:5s} {new['trials']:6d} trials: this {new_rate:6.1f}/s, baseline {old_rate:6.1f}/s "
            f"per CPU s ({new['trials'] / new['wall_s']:.1f} vs {old['trials'] / old['wall_s']:.1f} per wall s): "
            f"{new_rate / old_rate:.2f}x  "
            f"[target >= {TARGET_PER_WORKER:.0f}/s: {verdict(new_rate >= TARGET_PER_WORKER)}]"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--object", default="bar", help="the object of the 1 vs 2 worker runs")
    parser.add_argument("--trials", type=int, default=1000, help="trials per object")
    parser.add_argument("--trials-per-scene", type=int, default=10)
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", default="all", help="objects of the full run (name or set)")
    parser.add_argument("--no-full", action="store_true", help="skip the run over all objects")
    parser.add_argument("--progress", action="store_true", help="show the collectors' progress bars")
    parser.add_argument("--out-dir", type=Path, default=Path("runs/bench_collect"))
    parser.add_argument("--baseline", type=Path, default=None, help="a folder holding another grasp_env to compare")
    parser.add_argument(
        "--baseline-trials-per-object", type=int, default=100, help="trials per object of the all-objects comparison"
    )
    parser.add_argument("--baseline-only", action="store_true", help="only the comparison with --baseline")
    parser.add_argument("--measure", default=None, help=argparse.SUPPRESS)  # objects, in a child process
    args = parser.parse_args()
    require_at_least(
        1,
        trials=args.trials,
        trials_per_scene=args.trials_per_scene,
        image_size=args.image_size,
        baseline_trials_per_object=args.baseline_trials_per_object,
    )
    args.out_dir.mkdir(parents=True, exist_ok=True)
    if args.measure is not None:
        objects = args.measure if args.measure in ("all", "simple", "complex") else [args.measure]
        _, summary = timed_collect(args.out_dir / "measure.h5", objects, args.trials, 0, args)
        print(json.dumps({"trials": summary["trials"], "cpu_s": summary["cpu_s"], "wall_s": summary["wall_s"]}))
        return
    if args.baseline is not None:
        compare_with_baseline(args)
        if args.baseline_only:
            return
    print(
        f"robot=gripper, {args.image_size}x{args.image_size} images, {args.trials_per_scene} trials per scene, "
        f"seed {args.seed}"
    )

    one, one_summary = timed_collect(args.out_dir / "one_w1.h5", [args.object], args.trials, 1, args)
    two, two_summary = timed_collect(args.out_dir / "one_w2.h5", [args.object], args.trials, 2, args)
    print(
        f"{args.trials} trials of {args.object}: 1 worker {one:.1f} s ({args.trials / one:.1f} trials/s), "
        f"2 workers {two:.1f} s ({args.trials / two:.1f} trials/s)  "
        f"[target <= {TARGET_ONE_OBJECT_S:.0f} s for 1000: "
        f"{verdict(two * 1000 / args.trials <= TARGET_ONE_OBJECT_S)}]"
    )
    print(
        f"speed-up of 2 workers over 1: {one / two:.2f}x  [target >= {TARGET_SPEEDUP}x: "
        f"{verdict(one / two >= TARGET_SPEEDUP)}]; the main process used {two_summary['cpu_s']:.1f} s CPU "
        f"of the 2-worker run"
    )
    wall, in_process = timed_collect(args.out_dir / "one_w0.h5", [args.object], args.trials, 0, args)
    print(
        f"in this process (workers=0): {wall:.1f} s wall, {in_process['cpu_s']:.1f} s CPU; 2 free cores would need "
        f"about {in_process['cpu_s'] / 2:.1f} s for these trials"
    )
    n_all = len(object_names())
    projected = two * n_all * 1000 / args.trials
    print(f"projected {n_all} objects x 1000 trials on 2 workers (from {args.object}): {projected:.0f} s")
    print(f"bytes on disk per 1000 trials ({args.object}): {one_summary['bytes_per_1000_trials'] / 1e6:.3f} MB")
    if args.no_full:
        return

    full, summary = timed_collect(args.out_dir / "full_w2.h5", args.objects, args.trials, 2, args)
    n = len(summary["objects"])
    print(
        f"measured {n} objects x {args.trials} trials on 2 workers: {full:.0f} s "
        f"({summary['trials'] / full:.1f} trials/s)"
        + (
            f"  [target <= {TARGET_FULL_S:.0f} s for 11 x 1000: {verdict(full <= TARGET_FULL_S)}]"
            if n == n_all and args.trials == 1000
            else ""
        )
    )
    print(
        f"bytes on disk per 1000 trials (all objects): {summary['bytes_per_1000_trials'] / 1e6:.3f} MB "
        f"({summary['bytes'] / 1e6:.1f} MB for {summary['trials']} trials)"
    )
    lo, hi = TARGET_RATIO
    print(f"quasi-random success ratio per object ({args.trials} trials each)  [target {lo:.0%} .. {hi:.0%}]:")
    for name, row in summary["objects"].items():
        ratio = row["success_ratio"]
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(row["failure_reasons"].items(), key=lambda kv: -kv[1]))
        print(
            f"  {name:<18} {ratio:6.3f}  ({row['successes']}/{row['trials']})  {verdict(lo <= ratio <= hi):<6}  "
            f"{reasons}"
        )


if __name__ == "__main__":
    run_script(main)
