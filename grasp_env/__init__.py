"""grasp_env: a Gymnasium grasping world on pybullet (UR-10 + jaw gripper + eye-in-hand RGBD camera).

``import grasp_env`` registers ``GraspTuple-v0`` (one grasp per episode) and ``GraspClear-v0`` (clearing a table of
several objects, one grasp per step); ``gymnasium.make("grasp_env:GraspTuple-v0")`` works too.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

from grasp_env.conventions import CLEAR_ENV_ID, ENV_ID

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="grasp_env.envs.grasp_tuple:GraspTupleEnv")
if CLEAR_ENV_ID not in registry:
    register(id=CLEAR_ENV_ID, entry_point="grasp_env.envs.grasp_clear:GraspClearEnv")

__all__ = ["CLEAR_ENV_ID", "ENV_ID", "__version__"]
