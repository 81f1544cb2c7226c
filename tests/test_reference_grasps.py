"""The success check discriminates: on every built-in object, in both robot modes, over several random
poses, the known-good reference grasps succeed and the known-bad ones fail (each grasp tried on the
identical restored scene). scripts/bench/check_reference_grasps.py measures the rates over many more poses."""

import pytest

from grasp_env.envs.grasp_tuple import GraspTupleEnv
from grasp_env.envs.reference_grasps import try_reference_grasps
from grasp_env.objects import OBJECT_SETS

POSES = 3


@pytest.mark.parametrize("robot", ["gripper", "ur10"])
@pytest.mark.parametrize("name", OBJECT_SETS["all"])
def test_good_grasps_succeed_and_bad_grasps_fail(name, robot):
    env = GraspTupleEnv(objects=name, robot=robot, image_size=128)
    try:
        results = try_reference_grasps(env, POSES, seed=1000)
    finally:
        env.close()
    assert any(r.grasp.expect_success for r in results) and any(not r.grasp.expect_success for r in results)
    for result in results:
        expected = [result.grasp.expect_success] * POSES
        assert result.successes == expected, (
            f"{name} ({robot}): {result.grasp.note!r} expected success={result.grasp.expect_success}, "
            f"got {result.successes} ({result.reasons})"
        )
