"""Old-vs-new physics: record grasp trials with one version of grasp_env, replay them with another, and
print how often the outcomes agree (overall, per robot mode and per object).

A record holds, per trial, the settled scene, the action and the outcome (success, failure reason, lift,
physics steps). On each settled scene, ``--trials-per-scene`` grasps are drawn as the collector draws them
(the paper's quasi-random policy; most of them miss the object, so no physics decides them) and as many
on-object grasps (a random pixel of the object's mask, a random theta: the physics decides every one). Replaying
restores each stored scene (``reset(options={"scene": ...})``) and executes the stored action, so old and new physics
see the same scenes and the same actions. The script uses only GraspTuple-v0's public API, so it records with any
version of the package put first on the path, e.g. today's ``main`` exported to a folder:

    git archive main | tar -x -C runs/physics/main_code
    PYTHONPATH=runs/physics/main_code python scripts/bench/validate_physics.py record runs/physics/reference.json
    python scripts/bench/validate_physics.py replay runs/physics/reference.json      # this checkout's physics

Replaying a record with the code that made it agrees on every trial (scene replay is bit-identical).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from bench_env import on_object_action  # a script's own folder (scripts/bench/) is on its path

import grasp_env
from grasp_env.cli import require_at_least, run_script
from grasp_env.collection.policies import QuasiRandomPolicy
from grasp_env.conventions import OBJECT_SETS
from grasp_env.envs.grasp_tuple import GraspTupleEnv

#: Failure reasons decided before any physics runs: trials with them agree trivially.
NO_PHYSICS = ("nothing_under_pixel", "unreachable")
TARGET_AGREEMENT = 0.97


def code_version() -> dict[str, Any]:
    """Where the grasp_env in use lives and its git commit (when it is a checkout)."""
    package = Path(grasp_env.__file__).resolve().parent
    try:  # only when the package's files are tracked there (an exported copy under runs/ is not)
        git = ["git", "-C", str(package)]
        subprocess.run([*git, "ls-files", "--error-unmatch", "__init__.py"], capture_output=True, check=True)
        commit = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = bool(
            subprocess.run(
                [*git, "status", "--porcelain", "."], capture_output=True, text=True, check=True
            ).stdout.strip()
        )
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = None, None
    return {"grasp_env": str(package), "commit": commit, "uncommitted_changes": dirty}


def record(
    objects: list[str], robots: list[str], scenes_per_object: dict[str, int], trials_per_scene: int, seed: int
) -> list[dict[str, Any]]:
    """Trials on freshly settled scenes: ``scenes_per_object[robot]`` scenes per object and robot, each with
    ``trials_per_scene`` quasi-random grasps and as many on-object grasps."""
    quasi_random = QuasiRandomPolicy()
    rows = []
    for robot in robots:
        for index, name in enumerate(objects):
            env = GraspTupleEnv(objects=name, robot=robot)
            for k in range(scenes_per_object[robot]):
                _, info = env.reset(seed=seed + 1000 * index + k)
                scene = info["scene"]
                rng = np.random.default_rng([seed, index, k])
                for policy in ["quasi_random"] * trials_per_scene + ["on_object"] * trials_per_scene:
                    observation, info = env.reset(options={"scene": scene})
                    action = (
                        quasi_random(observation, info, rng)
                        if policy == "quasi_random"
                        else on_object_action(rng, info["mask"])
                    )
                    outcome = env.step(action)[4]
                    rows.append(
                        {
                            "robot": robot,
                            "object": name,
                            "policy": policy,
                            "scene": scene,
                            "action": [float(a) for a in action],
                            **_outcome(outcome),
                        }
                    )
            env.close()
    return rows


def _outcome(info: dict[str, Any]) -> dict[str, Any]:
    return {
        "success": bool(info["is_success"]),
        "failure_reason": info["failure_reason"],
        "lift_height": float(info["lift_height"]),
        "sim_steps": int(info["sim_steps"]),
    }


def replay(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The outcome of every recorded trial under this checkout's physics (one env per robot and object)."""
    envs: dict[tuple[str, str], GraspTupleEnv] = {}
    results = []
    for row in rows:
        key = (row["robot"], row["object"])
        if key not in envs:
            envs[key] = GraspTupleEnv(objects=row["object"], robot=row["robot"])
        env = envs[key]
        env.reset(options={"scene": row["scene"]})
        results.append(_outcome(env.step(np.asarray(row["action"], dtype=np.float32))[4]))
    for env in envs.values():
        env.close()
    return results


def agreement_table(rows: list[dict[str, Any]], new: list[dict[str, Any]]) -> list[tuple[str, str, dict[str, float]]]:
    """Per (robot, object) and per robot ("all"): trials, agreement of success, on the trials whose
    physics ran, of the failure reason, of the whole outcome (the lift height and the steps too), and
    the old and new success rates and steps per trial."""
    groups: dict[tuple[str, str], list[int]] = defaultdict(list)
    for i, row in enumerate(rows):
        groups[(row["robot"], row["object"])].append(i)
    for robot in dict.fromkeys(row["robot"] for row in rows):
        groups[(robot, "all")] = [i for i, row in enumerate(rows) if row["robot"] == robot]
        groups[(robot, "all on_object")] = [
            i for i, row in enumerate(rows) if row["robot"] == robot and row["policy"] == "on_object"
        ]
    groups[("all", "all")] = list(range(len(rows)))
    table = []
    for (robot, name), indices in groups.items():
        same = np.array([rows[i]["success"] == new[i]["success"] for i in indices])
        physics = np.array([rows[i]["failure_reason"] not in NO_PHYSICS for i in indices])
        table.append(
            (
                robot,
                name,
                {
                    "trials": len(indices),
                    "physics_trials": int(physics.sum()),
                    "agreement": float(same.mean()),
                    "physics_agreement": float(same[physics].mean()) if physics.any() else float("nan"),
                    "reason_agreement": float(
                        np.mean([rows[i]["failure_reason"] == new[i]["failure_reason"] for i in indices])
                    ),
                    "identical": float(np.mean([all(rows[i][k] == new[i][k] for k in new[i]) for i in indices])),
                    "old_success": float(np.mean([rows[i]["success"] for i in indices])),
                    "new_success": float(np.mean([new[i]["success"] for i in indices])),
                    "old_steps": float(np.mean([rows[i]["sim_steps"] for i in indices])),
                    "new_steps": float(np.mean([new[i]["sim_steps"] for i in indices])),
                },
            )
        )
    return table


def print_agreement(table: list[tuple[str, str, dict[str, float]]], target: float) -> bool:
    """Prints the table; True when every robot's agreement reaches ``target``, over all its trials and
    over those whose physics ran."""
    print(
        f"{'robot':8s} {'object':18s} {'trials':>6s} {'physics':>7s} {'agree':>6s} {'agree*':>6s} {'reason':>6s} "
        f"{'same':>6s} {'old ok':>6s} {'new ok':>6s} {'old st':>6s} {'new st':>6s}"
    )
    ok = True
    for robot, name, r in table:
        print(
            f"{robot:8s} {name:18s} {r['trials']:6d} {r['physics_trials']:7d} {r['agreement']:6.3f} "
            f"{r['physics_agreement']:6.3f} {r['reason_agreement']:6.3f} {r['identical']:6.3f} {r['old_success']:6.3f} "
            f"{r['new_success']:6.3f} {r['old_steps']:6.1f} {r['new_steps']:6.1f}"
        )
        if name == "all":
            ok &= r["agreement"] >= target and r["physics_agreement"] >= target
    print(
        "(agree: same success/failure; agree*: the same on the trials whose physics ran, i.e. not "
        f"{' / '.join(NO_PHYSICS)}; reason: same failure reason; same: the "
        "whole outcome identical, lift height and steps included; ok: success rate; st: physics steps per trial)"
    )
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="record trials with the grasp_env on the path")
    rec.add_argument("path", type=Path)
    rec.add_argument("--objects", nargs="*", default=list(OBJECT_SETS["all"]))
    rec.add_argument("--gripper-scenes", type=int, default=10, help="scenes per object, robot=gripper")
    rec.add_argument("--ur10-scenes", type=int, default=5, help="scenes per object, robot=ur10")
    rec.add_argument("--trials-per-scene", type=int, default=10, help="of each kind: quasi-random and on-object")
    rec.add_argument("--seed", type=int, default=12000)
    rec.add_argument("--note", default="", help="stored with the record, e.g. the commit the code was exported from")
    rep = sub.add_parser("replay", help="replay a record with the grasp_env on the path and compare")
    rep.add_argument("path", type=Path)
    rep.add_argument("--target", type=float, default=TARGET_AGREEMENT)
    rep.add_argument("--robots", nargs="*", default=None, help="replay only these robot modes")
    args = parser.parse_args()
    if args.command == "record":
        require_at_least(0, gripper_scenes=args.gripper_scenes, ur10_scenes=args.ur10_scenes)
        require_at_least(1, trials_per_scene=args.trials_per_scene)

    version = code_version()
    print(f"grasp_env from {version['grasp_env']} (commit {version['commit']})")
    if args.command == "record":
        counts = {"gripper": args.gripper_scenes, "ur10": args.ur10_scenes}
        robots = [robot for robot, count in counts.items() if count > 0]
        start, cpu = time.perf_counter(), time.process_time()
        rows = record(args.objects, robots, counts, args.trials_per_scene, args.seed)
        args.path.parent.mkdir(parents=True, exist_ok=True)
        header = {"version": version, "note": args.note, "seed": args.seed, "trials_per_scene": args.trials_per_scene}
        args.path.write_text(json.dumps({"header": header, "trials": rows}))
        print(
            f"recorded {len(rows)} trials ({dict(Counter(r['robot'] for r in rows))}) in "
            f"{time.perf_counter() - start:.0f} s wall, {time.process_time() - cpu:.0f} s CPU -> {args.path}"
        )
        return 0

    data = json.loads(args.path.read_text())
    rows = [r for r in data["trials"] if args.robots is None or r["robot"] in args.robots]
    print(f"record: {len(rows)} trials from {data['header']['version']} {data['header'].get('note', '')}")
    start, cpu = time.perf_counter(), time.process_time()
    new = replay(rows)
    print(f"replayed in {time.perf_counter() - start:.0f} s wall, {time.process_time() - cpu:.0f} s CPU")
    ok = print_agreement(agreement_table(rows, new), args.target)
    print(f"agreement per robot >= {args.target} (all trials and physics trials): {'ok' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    run_script(main)
