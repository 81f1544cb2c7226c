"""The simulator: one pybullet client per env (bullet), the world and its table (world), the pinhole camera
(camera), UR-10 kinematics (kinematics), the robots (robots) and their jaw gripper (gripper), rigid transforms
(transforms) and the execution and judging of one grasp trial (grasping).

The names are loaded on first use, so that importing one module of the package (a constant of the gripper, the
collection spec) does not load pybullet.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from grasp_env.lazy import lazy_attribute

if TYPE_CHECKING:
    from grasp_env.sim.bullet import (
        BulletClient, CONNECT_ECHO, IMPORT_BANNER, OwnedClient, filtered_fd_output, pybullet
    )
    from grasp_env.sim.camera import (
        Camera, CameraIntrinsics, deproject
    )
    from grasp_env.sim.grasping import (
        BLOCKED_FORCE, CHECK_EVERY, CLOSED_OPENING, CLOSE_TIMEOUT, EMPTY_HEIGHT, GRIP_NORMAL_COSINE,
        GraspExecutor, GraspOutcome, HOLD_STILL_STEPS, HOLD_TIME, SUCCESS_LIFT, grasp_pose_from_pixel
    )
    from grasp_env.sim.gripper import (
        FINGER_SPEED, GRASP_DEPTH, GRIPPER_MAX_OPENING, GRIP_FORCE, MIN_FINGERTIP_HEIGHT, PAD_FRICTION,
        PAD_HEIGHT, PAD_THICKNESS, PAD_WIDTH
    )
    from grasp_env.sim.kinematics import (
        DH_A, DH_ALPHA, DH_D, ELBOW_UP_WRIST_DOWN_SEED, JOINT_ACCELERATION_LIMITS, JOINT_EFFORT_LIMITS,
        JOINT_LIMITS, JOINT_NAMES, JOINT_VELOCITY_LIMITS, LINK_MASSES, URDF_PATH, cartesian_line_path,
        forward_kinematics, home_configuration, inverse_kinematics, inverse_kinematics_all, jacobian,
        joint_frames, joint_space_path, pose_error
    )
    from grasp_env.sim.robots import (
        CAMERA_FOV_Y_DEG, CAMERA_HEIGHT, DOWN, FLANGE_TO_CAMERA, FLANGE_TO_TCP, FreeGripper, GraspPlan,
        GraspPlanner, JAWS_MOVING_SPEED, MAX_FINGER_TRAVEL, ROBOTS, Robot, StopCondition, TCP_TO_FLANGE, UR10,
        WORKSPACE_CENTRE, home_camera, home_tcp_pose, line_waypoints, solve_line, top_down_tcp_pose
    )
    from grasp_env.sim.transforms import (
        matrix_to_pose, matrix_to_quaternion, pose_matrix, quaternion_angle, quaternion_to_matrix,
        rotation_from_rpy, rotation_x, rotation_z, rpy_from_rotation, translation, yaw_quaternion
    )
    from grasp_env.sim.world import (
        DisplayUnavailableError, GRAVITY, RENDERERS, REST_ANGULAR_SPEED, REST_SPEED, SAMPLE_OFFSETS,
        SOLVER_ITERATIONS, Settling, Simulation, TABLE_CENTRE_XY, TABLE_COLOUR, TABLE_FRICTION,
        TABLE_HALF_EXTENTS, TIME_STEP, asset_path, check_gui_display
    )

_EXPORTS: dict[str, tuple[str, ...]] = {
    "grasp_env.sim.bullet": (
        "BulletClient", "CONNECT_ECHO", "IMPORT_BANNER", "OwnedClient", "filtered_fd_output", "pybullet"
    ),
    "grasp_env.sim.camera": (
        "Camera", "CameraIntrinsics", "deproject"
    ),
    "grasp_env.sim.grasping": (
        "BLOCKED_FORCE", "CHECK_EVERY", "CLOSED_OPENING", "CLOSE_TIMEOUT", "EMPTY_HEIGHT", "GRIP_NORMAL_COSINE",
        "GraspExecutor", "GraspOutcome", "HOLD_STILL_STEPS", "HOLD_TIME", "SUCCESS_LIFT",
        "grasp_pose_from_pixel"
    ),
    "grasp_env.sim.gripper": (
        "FINGER_SPEED", "GRASP_DEPTH", "GRIPPER_MAX_OPENING", "GRIP_FORCE", "MIN_FINGERTIP_HEIGHT",
        "PAD_FRICTION", "PAD_HEIGHT", "PAD_THICKNESS", "PAD_WIDTH"
    ),
    "grasp_env.sim.kinematics": (
        "DH_A", "DH_ALPHA", "DH_D", "ELBOW_UP_WRIST_DOWN_SEED", "JOINT_ACCELERATION_LIMITS",
        "JOINT_EFFORT_LIMITS", "JOINT_LIMITS", "JOINT_NAMES", "JOINT_VELOCITY_LIMITS", "LINK_MASSES",
        "URDF_PATH", "cartesian_line_path", "forward_kinematics", "home_configuration", "inverse_kinematics",
        "inverse_kinematics_all", "jacobian", "joint_frames", "joint_space_path", "pose_error"
    ),
    "grasp_env.sim.robots": (
        "CAMERA_FOV_Y_DEG", "CAMERA_HEIGHT", "DOWN", "FLANGE_TO_CAMERA", "FLANGE_TO_TCP", "FreeGripper",
        "GraspPlan", "GraspPlanner", "JAWS_MOVING_SPEED", "MAX_FINGER_TRAVEL", "ROBOTS", "Robot",
        "StopCondition", "TCP_TO_FLANGE", "UR10", "WORKSPACE_CENTRE", "home_camera", "home_tcp_pose",
        "line_waypoints", "solve_line", "top_down_tcp_pose"
    ),
    "grasp_env.sim.transforms": (
        "matrix_to_pose", "matrix_to_quaternion", "pose_matrix", "quaternion_angle", "quaternion_to_matrix",
        "rotation_from_rpy", "rotation_x", "rotation_z", "rpy_from_rotation", "translation", "yaw_quaternion"
    ),
    "grasp_env.sim.world": (
        "DisplayUnavailableError", "GRAVITY", "RENDERERS", "REST_ANGULAR_SPEED", "REST_SPEED", "SAMPLE_OFFSETS",
        "SOLVER_ITERATIONS", "Settling", "Simulation", "TABLE_CENTRE_XY", "TABLE_COLOUR", "TABLE_FRICTION",
        "TABLE_HALF_EXTENTS", "TIME_STEP", "asset_path", "check_gui_display"
    ),
}

__all__ = [
    "BLOCKED_FORCE", "BulletClient", "CAMERA_FOV_Y_DEG", "CAMERA_HEIGHT", "CHECK_EVERY", "CLOSED_OPENING",
    "CLOSE_TIMEOUT", "CONNECT_ECHO", "Camera", "CameraIntrinsics", "DH_A", "DH_ALPHA", "DH_D", "DOWN",
    "DisplayUnavailableError", "ELBOW_UP_WRIST_DOWN_SEED", "EMPTY_HEIGHT", "FINGER_SPEED", "FLANGE_TO_CAMERA",
    "FLANGE_TO_TCP", "FreeGripper", "GRASP_DEPTH", "GRAVITY", "GRIPPER_MAX_OPENING", "GRIP_FORCE",
    "GRIP_NORMAL_COSINE", "GraspExecutor", "GraspOutcome", "GraspPlan", "GraspPlanner", "HOLD_STILL_STEPS",
    "HOLD_TIME", "IMPORT_BANNER", "JAWS_MOVING_SPEED", "JOINT_ACCELERATION_LIMITS", "JOINT_EFFORT_LIMITS",
    "JOINT_LIMITS", "JOINT_NAMES", "JOINT_VELOCITY_LIMITS", "LINK_MASSES", "MAX_FINGER_TRAVEL",
    "MIN_FINGERTIP_HEIGHT", "OwnedClient", "PAD_FRICTION", "PAD_HEIGHT", "PAD_THICKNESS", "PAD_WIDTH",
    "RENDERERS", "REST_ANGULAR_SPEED", "REST_SPEED", "ROBOTS", "Robot", "SAMPLE_OFFSETS", "SOLVER_ITERATIONS",
    "SUCCESS_LIFT", "Settling", "Simulation", "StopCondition", "TABLE_CENTRE_XY", "TABLE_COLOUR",
    "TABLE_FRICTION", "TABLE_HALF_EXTENTS", "TCP_TO_FLANGE", "TIME_STEP", "UR10", "URDF_PATH",
    "WORKSPACE_CENTRE", "asset_path", "cartesian_line_path", "check_gui_display", "deproject",
    "filtered_fd_output", "forward_kinematics", "grasp_pose_from_pixel", "home_camera", "home_configuration",
    "home_tcp_pose", "inverse_kinematics", "inverse_kinematics_all", "jacobian", "joint_frames",
    "joint_space_path", "line_waypoints", "matrix_to_pose", "matrix_to_quaternion", "pose_error", "pose_matrix",
    "pybullet", "quaternion_angle", "quaternion_to_matrix", "rotation_from_rpy", "rotation_x", "rotation_z",
    "rpy_from_rotation", "solve_line", "top_down_tcp_pose", "translation", "yaw_quaternion"
]


def __getattr__(name: str) -> Any:
    return lazy_attribute(__name__, _EXPORTS, name)
