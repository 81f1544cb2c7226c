"""grasp_env: a Gymnasium grasping world on pybullet (UR-10 + jaw gripper + eye-in-hand RGBD camera).

``import grasp_env`` registers ``GraspTuple-v0``; ``gymnasium.make("grasp_env:GraspTuple-v0")`` works too.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

from grasp_env.conventions import ENV_ID

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="grasp_env.env:GraspTupleEnv")

__all__ = ["ENV_ID", "__version__"]
