"""The grasp executor: the hold ends once the object is still in the jaws, and judges as the full hold does."""

import numpy as np

import grasp_env.sim.grasping as grasping
from grasp_env.collection.policies import PrincipalAxisPolicy
from grasp_env.envs.grasp_tuple import GraspTupleEnv


def centred_grasps(robot: str, monkeypatch, full_hold: bool) -> list[tuple]:
    """Outcomes of principal-axis grasps on a few bar scenes: (success, reason, lift height, steps)."""
    if full_hold:
        monkeypatch.setattr(grasping, "HOLD_STILL_STEPS", 10**9)
    environment = GraspTupleEnv(objects="bar", robot=robot, image_size=64)
    policy = PrincipalAxisPolicy()
    outcomes = []
    for seed in range(3):
        obs, info = environment.reset(seed=seed)
        step = environment.step(policy(obs, info, np.random.default_rng(0)))[4]
        outcomes.append((step["is_success"], step["failure_reason"], step["lift_height"], step["sim_steps"]))
    environment.close()
    monkeypatch.undo()
    return outcomes


def test_a_still_object_ends_the_hold_early_with_the_same_outcome(monkeypatch):
    # A bar held across its middle by the free gripper comes to rest in the jaws (held by the arm, it
    # slides down at a few mm/s, so its hold runs the full 0.5 s).
    early = centred_grasps("gripper", monkeypatch, full_hold=False)
    full = centred_grasps("gripper", monkeypatch, full_hold=True)
    hold_steps = round(grasping.HOLD_TIME * 240)
    for (success, reason, lift, steps), (full_success, full_reason, full_lift, full_steps) in zip(early, full):
        assert success and full_success and reason == full_reason == "none"
        assert abs(lift - full_lift) < 1e-3, "a still object does not move over the rest of the hold"
        assert full_steps - hold_steps + grasping.HOLD_STILL_STEPS <= steps < full_steps
