"""The parallel two-jaw gripper's specification, shared by the robot, the grasp executor, the object
designs and the drawings (plain constants: importable without pybullet). ``assets/gripper.urdf``
builds the same geometry; tests/test_robots.py checks that the two agree."""

GRIPPER_MAX_OPENING = 0.085  # m between the pads, fully open
PAD_WIDTH = 0.022  # m, across the closing axis
PAD_HEIGHT = 0.045  # m
PAD_THICKNESS = 0.008  # m, along the closing axis
PAD_FRICTION = 1.0  # lateral friction coefficient of the rubber pads
GRIP_FORCE = 40.0  # N per finger (finite: a heavy object held far from its centre of mass turns)
FINGER_SPEED = 0.3  # m/s per finger

GRASP_DEPTH = 0.02  # m: the fingertips go this far below the surface seen at the grasp pixel ...
MIN_FINGERTIP_HEIGHT = 0.003  # m: ... but never lower than this above the table
