"""Inspect objects: size, mass, centre-of-mass offset, narrowest grasp, stability, and how they settle in the env.

    python scripts/inspect_objects.py --objects generated --drops 10
    python scripts/inspect_objects.py --objects generated:hard all --drops 5 --out runs/inspect/hard.json

Per object: its size (mm), mass (g), centre-of-mass offset (a fraction of the half-length along x), the
narrowest grasp within the grasp depth (grasp_env.objects.fit), how far its centre of mass lies inside its
support polygon (mm), and over ``--drops`` env resets (seeds 0, 1, ...): the simulation steps the env took to
settle the object (mean, max, as ``info["settle"]`` reports them), how many drops were still moving at the
env's cap and dropped again, and how far the object moved in ``--after-steps`` steps once the stored scene was
put back at rest (a scene stored while moving drifts on replay). Success rates: scripts/evaluate.py
with ``--policy analytic`` or ``--policy quasi_random``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from grasp_env.cli import require_at_least, run_script


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", nargs="+", default=["generated"], help="object names, sets, families or paths")
    parser.add_argument("--drops", type=int, default=10, help="env resets per object")
    parser.add_argument("--after-steps", type=int, default=240, help="steps the stored scene is watched for")
    parser.add_argument("--robot", default="gripper", choices=["gripper", "ur10"])
    parser.add_argument("--out", type=Path, help="write the rows as JSON")
    args = parser.parse_args()
    require_at_least(1, drops=args.drops, after_steps=args.after_steps)

    import numpy as np

    from grasp_env.envs.grasp_tuple import GraspTupleEnv
    from grasp_env.envs.scenes import SETTLE_MAX_STEPS
    from grasp_env.objects import mass_offset_of, measure_fit, resolve_objects, set_members, support_margin

    entries = [name for entry in args.objects for name in set_members(entry) or (entry,)]
    rows = []
    for entry in entries:
        (obj,) = resolve_objects(entry)
        fit = measure_fit(obj)
        env = GraspTupleEnv(objects=[entry], robot=args.robot, image_size=64)
        client = env.sim.client
        steps, redrawn, drift = [], [], []
        try:
            for seed in range(args.drops):
                _, info = env.reset(seed=seed)
                steps.append(info["settle"]["steps"])
                redrawn.append(info["settle"]["drops"] - 1)
                start = np.asarray(client.getBasePositionAndOrientation(env.object_body)[0])
                moved = 0.0
                for _ in range(args.after_steps):  # the stored scene, put back at rest: does it stay?
                    env.sim.step()
                    position = np.asarray(client.getBasePositionAndOrientation(env.object_body)[0])
                    moved = max(moved, float(np.linalg.norm(position - start)))
                drift.append(moved)
        finally:
            env.close()
        row = {
            "object": obj.key,
            "size_mm": [round(v * 1000) for v in fit.size],
            "mass_g": None if fit.mass is None else round(fit.mass * 1000),
            "grasp_mm": None if fit.grasp_width is None else round(fit.grasp_width * 1000),
            "settle_mean": float(np.mean(steps)),
            "settle_max": int(max(steps)),
            "redrawn": int(sum(redrawn)),
            "drift_mm": round(1000 * max(drift), 2),
        }
        if getattr(obj, "category", "") in ("simple", "complex", "generated"):
            row["mass_offset"] = round(mass_offset_of(obj), 2)
            row["support_mm"] = round(support_margin(obj) * 1000, 1)
        rows.append(row)
        print(" ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    mean_steps = np.mean([r["settle_mean"] for r in rows])
    print(
        f"{len(rows)} objects, {args.drops} drops each: settling took {mean_steps:.0f} "
        f"steps on average, at most {max(r['settle_max'] for r in rows)}; {sum(r['redrawn'] for r in rows)} drops "
        f"were still moving at the cap ({SETTLE_MAX_STEPS} steps) and dropped again; put back at rest, a stored "
        f"scene moved at most "
        f"{max(r['drift_mm'] for r in rows)} mm in {args.after_steps} steps"
    )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "objects": rows}, indent=1))
    return 0


if __name__ == "__main__":
    run_script(main)
