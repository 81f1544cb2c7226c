"""Trying an object's reference grasps (known good and known bad, in its own frame) in the env.

Used by the tests (a few poses) and by ``scripts/bench/check_reference_grasps.py`` (many poses), which
together show that the success check discriminates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_env.envs.grasp_tuple import GraspTupleEnv
from grasp_env.objects import ReferenceGrasp
from grasp_env.sim.transforms import quaternion_to_matrix


def reference_grasp_action(env: GraspTupleEnv, grasp: ReferenceGrasp) -> np.ndarray:
    """The action that executes ``grasp`` on the env's current scene (after a reset)."""
    pose = env.object_frame_pose()
    rotation = quaternion_to_matrix(pose[3:])
    point = pose[:3] + rotation @ np.array([grasp.x, grasp.y, 0.0])
    direction = rotation @ np.array([np.cos(grasp.yaw), np.sin(grasp.yaw), 0.0])
    direction[2] = 0.0
    return env.action_for_grasp_at(point[:2], direction / np.linalg.norm(direction))


@dataclass
class ReferenceResult:
    """Outcomes of one reference grasp over several random poses."""

    grasp: ReferenceGrasp
    successes: list[bool] = field(default_factory=list)
    reasons: list[str] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.successes)) if self.successes else float("nan")


def try_reference_grasps(env: GraspTupleEnv, poses: int, seed: int) -> list[ReferenceResult]:
    """Every reference grasp of the env's (single) object on ``poses`` random poses (seeds seed, seed+1, ...).

    Each grasp is tried on the identical restored scene.
    """
    if len(env.objects) != 1:
        raise ValueError(f"reference grasps are tried on a one-object env, got objects {env.object_names}")
    grasps = env.objects[0].reference_grasps
    results = [ReferenceResult(g) for g in grasps]
    for k in range(poses):
        _, info = env.reset(seed=seed + k)
        for result in results:
            env.reset(options={"scene": info["scene"]})
            _, reward, _, _, step_info = env.step(reference_grasp_action(env, result.grasp))
            result.successes.append(reward == 1.0)
            result.reasons.append(step_info["failure_reason"])
    return results
