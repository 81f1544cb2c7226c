"""UR-10 kinematics in pure numpy: DH model, FK, Jacobian, closed-form IK and joint paths.

Frames follow the standard (distal) Denavit-Hartenberg convention of Universal Robots:
``T_{i-1,i} = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``. Frame 0 is the arm's base frame (the
``base_link`` of ``assets/ur10.urdf``, z up along joint 1); frame 6 is the flange (``tool0``),
whose +z points out of the flange. With all joints at zero the arm lies stretched along the
base's -x axis, so a workspace on the base's +x side is reached with ``q1`` near +-pi.

A *tool* is the fixed flange -> TCP transform (4x4); every pose argument named ``tcp``/``target``
is the TCP pose in the base frame (the flange itself when ``tool`` is None).

All angles in radians, lengths in metres, times in seconds.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from grasp_env.conventions import wrap_low
from grasp_env.validate import check_positive

__all__ = [
    "DH_A",
    "DH_ALPHA",
    "DH_D",
    "ELBOW_UP_WRIST_DOWN_SEED",
    "JOINT_ACCELERATION_LIMITS",
    "JOINT_EFFORT_LIMITS",
    "JOINT_LIMITS",
    "JOINT_NAMES",
    "JOINT_VELOCITY_LIMITS",
    "LINK_MASSES",
    "URDF_PATH",
    "cartesian_line_path",
    "forward_kinematics",
    "home_configuration",
    "inverse_kinematics",
    "inverse_kinematics_all",
    "jacobian",
    "joint_frames",
    "joint_space_path",
    "pose_error",
]

# --- The public UR10 (CB-series) DH parameters -------------------------------------------------
DH_D = np.array([0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922])
DH_A = np.array([0.0, -0.612, -0.5723, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0])

JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
#: (2, 6): lower and upper position limits, the UR10's +-360 deg on every joint.
JOINT_LIMITS = np.array([[-2 * math.pi] * 6, [2 * math.pi] * 6])
#: UR10 spec: 120 deg/s base and shoulder, 180 deg/s elbow and wrists.
JOINT_VELOCITY_LIMITS = np.deg2rad([120.0, 120.0, 180.0, 180.0, 180.0, 180.0])
#: UR publishes no joint acceleration limit; this default reaches full speed in 0.5 s.
JOINT_ACCELERATION_LIMITS = 2.0 * JOINT_VELOCITY_LIMITS
JOINT_EFFORT_LIMITS = np.array([330.0, 330.0, 150.0, 56.0, 56.0, 56.0])
#: Masses (kg) of the public UR10 URDF: base, shoulder, upper arm, forearm, wrist 1, 2, 3.
LINK_MASSES = np.array([4.0, 7.778, 12.93, 3.87, 1.96, 1.96, 0.202])

#: The classic UR "home" (pi, -pi/2, pi/2, -pi/2, -pi/2, 0): upper arm vertical, forearm
#: horizontal over the base's +x side, flange at (0.688, 0.164, 0.647) looking straight down.
#: It lies on the elbow-up (elbow above the shoulder-wrist line), wrist-down (wrist 1 hanging
#: down) branch; seeding IK with it, as ``home_configuration`` does, selects that branch for
#: top-down TCPs over the workspace.
ELBOW_UP_WRIST_DOWN_SEED = np.array([math.pi, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])

URDF_PATH = Path(__file__).resolve().parents[1] / "assets" / "ur10.urdf"

#: Acceptance thresholds of an IK solution (position in m, rotation angle in rad).
IK_POSITION_TOLERANCE = 1e-6
IK_ROTATION_TOLERANCE = 1e-6

# Peak |s'| and |s''| of the quintic s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on tau in [0, 1].
_QUINTIC_PEAK_VELOCITY = 15.0 / 8.0
_QUINTIC_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
# Below this |sin q5| the wrist is taken as singular (q5 = 0 or pi) and q6 as near the seed's as
# the arm allows (q6 would otherwise come from rounding noise).
_WRIST_SINGULAR_SIN = 1e-12
_NEAR_WRIST_SINGULAR_SIN = 1e-6


def _dh_basis() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant (6, 4, 4) arrays C, S, K with T_{i-1,i}(q) = cos(q_i) C_i + sin(q_i) S_i + K_i."""
    ca = np.round(np.cos(DH_ALPHA), 15)  # exact zeros for alpha = +-pi/2
    sa = np.round(np.sin(DH_ALPHA), 15)
    C, S, K = np.zeros((6, 4, 4)), np.zeros((6, 4, 4)), np.zeros((6, 4, 4))
    C[:, 0, 0], C[:, 0, 3], C[:, 1, 1], C[:, 1, 2] = 1.0, DH_A, ca, -sa
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 0], S[:, 1, 3] = -ca, sa, 1.0, DH_A
    K[:, 2, 1], K[:, 2, 2], K[:, 2, 3], K[:, 3, 3] = sa, ca, DH_D, 1.0
    return C, S, K


_DH_C, _DH_S, _DH_K = _dh_basis()


# --- input checking ----------------------------------------------------------------------------
def _as_joints(q: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if arr.shape != (6,):
        raise ValueError(f"{name} must have shape (6,) (one angle per UR10 joint), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def _as_transform(T: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(T, dtype=float)
    if arr.shape != (4, 4):
        raise ValueError(f"{name} must be a (4, 4) homogeneous transform, got shape {arr.shape}")
    rows = arr.tolist()
    if not all(map(math.isfinite, rows[0] + rows[1] + rows[2] + rows[3])):
        raise ValueError(f"{name} must be finite, got {arr}")
    (r00, r01, r02, _), (r10, r11, r12, _), (r20, r21, r22, _), last = rows
    gram = (
        r00 * r00 + r10 * r10 + r20 * r20 - 1.0,
        r01 * r01 + r11 * r11 + r21 * r21 - 1.0,
        r02 * r02 + r12 * r12 + r22 * r22 - 1.0,
        r00 * r01 + r10 * r11 + r20 * r21,
        r00 * r02 + r10 * r12 + r20 * r22,
        r01 * r02 + r11 * r12 + r21 * r22,
    )
    det = r00 * (r11 * r22 - r12 * r21) - r01 * (r10 * r22 - r12 * r20) + r02 * (r10 * r21 - r11 * r20)
    if det < 0 or max(map(abs, gram)) > 1e-6:
        raise ValueError(f"{name}[:3, :3] must be a rotation matrix (orthonormal, det +1), got {arr[:3, :3]}")
    if last != [0.0, 0.0, 0.0, 1.0]:
        raise ValueError(f"{name}[3] must be [0, 0, 0, 1], got {last}")
    return arr


def _as_limits(limits: np.ndarray | None) -> np.ndarray:
    if limits is None:
        return JOINT_LIMITS
    arr = np.asarray(limits, dtype=float)
    if arr.shape != (2, 6) or not np.all(np.isfinite(arr)):
        raise ValueError(f"limits must be a finite (2, 6) array of [lower, upper], got {limits!r}")
    if np.any(arr[0] > arr[1]) or np.any(arr[0] < JOINT_LIMITS[0]) or np.any(arr[1] > JOINT_LIMITS[1]):
        raise ValueError(f"limits must satisfy -2pi <= lower <= upper <= 2pi per joint, got {arr}")
    return arr


# --- forward kinematics ------------------------------------------------------------------------
def _dh_transforms(q: np.ndarray) -> np.ndarray:
    """The six DH link transforms for joint angles q of shape (..., 6): (..., 6, 4, 4)."""
    return np.cos(q)[..., None, None] * _DH_C + np.sin(q)[..., None, None] * _DH_S + _DH_K


def _fk_batch(q: np.ndarray) -> np.ndarray:
    """Flange poses for joint angles q of shape (..., 6): (..., 4, 4)."""
    T = _dh_transforms(q)
    pairs = T[..., 0::2, :, :] @ T[..., 1::2, :, :]
    return pairs[..., 0, :, :] @ pairs[..., 1, :, :] @ pairs[..., 2, :, :]


def forward_kinematics(q: np.ndarray, tool: np.ndarray | None = None) -> np.ndarray:
    """Flange (``tool0``) pose in the base frame, or the TCP pose when ``tool`` is given: (4, 4)."""
    T = _fk_batch(_as_joints(q, "q"))
    return T if tool is None else T @ _as_transform(tool, "tool")


def joint_frames(q: np.ndarray) -> np.ndarray:
    """All DH frames 0..6 in the base frame: (7, 4, 4); frame i-1 holds joint i's axis as its z."""
    T = _dh_transforms(_as_joints(q, "q"))
    frames = np.empty((7, 4, 4))
    frames[0] = np.eye(4)
    for i in range(6):
        frames[i + 1] = frames[i] @ T[i]
    return frames


def jacobian(q: np.ndarray, tool: np.ndarray | None = None) -> np.ndarray:
    """Geometric Jacobian (6, 6) of the flange (or TCP) in the base frame: rows [v; omega]."""
    frames = joint_frames(q)
    end = frames[6] if tool is None else frames[6] @ _as_transform(tool, "tool")
    z = frames[:6, :3, 2]
    J = np.empty((6, 6))
    J[:3] = np.cross(z, end[:3, 3] - frames[:6, :3, 3]).T
    J[3:] = z.T
    return J


def _rotation_distance(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle (rad) of Ra^T Rb for rotation matrices (..., 3, 3), from ||Ra - Rb||_F = 2 sqrt(2) sin(angle / 2)."""
    frobenius = np.sqrt(np.square(Ra - Rb).sum(axis=(-2, -1)))
    return 2.0 * np.arcsin(np.minimum(frobenius / (2.0 * math.sqrt(2.0)), 1.0))


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Position distance (m) and rotation angle (rad) between two poses (4, 4)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), float(_rotation_distance(a[:3, :3], b[:3, :3]))


def _inverse_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of homogeneous transforms (..., 4, 4)."""
    R_t = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros(T.shape)
    out[..., :3, :3] = R_t
    out[..., :3, 3] = -(R_t @ T[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


# --- inverse kinematics ------------------------------------------------------------------------
# Derivation (frames as in the module docstring; X, Y, Z, p the flange axes and origin):
#  * z1 = (sin q1, -cos q1, 0) is horizontal and joints 2-4 are parallel to it, so every point of
#    the wrist lies d4 along z1 from the vertical plane of the arm: for the wrist centre
#    w = p - d6 Z (frame 5 origin), w . z1 = d4, i.e. r sin(q1 - atan2(wy, wx)) = d4: two q1.
#  * z1 = y4 in flange coordinates is (cos q6 sin q5, -sin q6 sin q5, cos q5), i.e. (X, Y, Z) . z1:
#    cos q5 = Z . z1, |sin q5| = |(X . z1, Y . z1)| (two signs: two q5 per q1), and q6 from the
#    angle of (X . z1, -Y . z1) / sin q5 (undetermined when sin q5 = 0, the wrist singularity:
#    q6 is then kept as near the seed's as the reach of the planar arm below allows).
#  * R04 = R06 Rz(-q6) Rx(pi/2) Rz(-q5) gives x4 = cos q5 (cos q6 X - sin q6 Y) - sin q5 Z and
#    z4 = -(sin q6 X + cos q6 Y); the frame 4 origin is w - d5 z4. In frame 1 coordinates
#    (x1 = (cos q1, sin q1, 0), y1 = (0, 0, 1)) joints 2-4 are a planar 3R arm with links a2, a3:
#    two elbows q3 from the law of cosines, then q2, and q4 = (q2 + q3 + q4) - q2 - q3 where the sum
#    is the angle of x4 in that plane.
_LIMIT_SLACK = 1e-9  # rad
_DOMAIN_SLACK = 1e-6  # sines/cosines this far beyond +-1 are taken as +-1; the FK check has the last word


def _singular_wrist_q6(
    q6_seed: float,
    c1: float,
    s1: float,
    w: tuple[float, float, float],
    x: tuple[float, float, float],
    y: tuple[float, float, float],
) -> float:
    """q6 nearest the seed when sin q5 = 0 (then only q4 + cos(q5) q6 is fixed by the orientation).

    q6 also moves the frame 4 origin, o = w + d5 (sin q6 x + cos q6 y), on a circle in the arm's
    plane; q6 is kept where o stays within the planar arm's reach |a2| - |a3| <= |o| <= |a2| + |a3|.
    """
    d1, d5 = float(DH_D[0]), float(DH_D[4])
    a2, a3 = float(DH_A[1]), float(DH_A[2])
    wu, wv = c1 * w[0] + s1 * w[1], w[2] - d1  # in-plane coordinates (along x1 and y1)
    A = wu * (c1 * x[0] + s1 * x[1]) + wv * x[2]
    B = wu * (c1 * y[0] + s1 * y[1]) + wv * y[2]
    R = math.hypot(A, B)
    if R < 1e-12:
        return q6_seed
    base = wu * wu + wv * wv + d5 * d5
    # |o|^2 = base + 2 d5 R cos(q6 - gamma)
    low = ((a2 - a3) ** 2 - base) / (2 * d5 * R)
    high = ((a2 + a3) ** 2 - base) / (2 * d5 * R)
    if low > 1.0 + _DOMAIN_SLACK or high < -1.0 - _DOMAIN_SLACK or low > high:
        return q6_seed
    gamma = math.atan2(A, B)
    delta = wrap_low(q6_seed - gamma, math.pi)
    smallest = math.acos(max(-1.0, min(high, 1.0)))
    largest = math.acos(max(-1.0, min(low, 1.0)))
    magnitude = min(max(abs(delta), smallest), largest)
    return gamma + math.copysign(magnitude, delta)


def _ik_branches(flange: np.ndarray, q6_if_singular: float, near_singular: bool = False) -> np.ndarray:
    """The closed-form candidates (K, 6), K <= 8, for a flange pose; unverified, angles unwrapped.

    With ``near_singular``, a wrist within ``_NEAR_WRIST_SINGULAR_SIN`` of its singularity is solved as
    singular (q6 is ill-conditioned there, and the regular formula can miss the pose)."""
    d1, _, _, d4, d5, d6 = DH_D.tolist()
    a2, a3 = float(DH_A[1]), float(DH_A[2])
    (x0, y0, z0, px), (x1, y1, z1, py), (x2, y2, z2, pz), _ = flange.tolist()
    wx, wy, wz = px - d6 * z0, py - d6 * z1, pz - d6 * z2
    r = math.hypot(wx, wy)
    if r == 0.0 or d4 / r > 1.0 + _DOMAIN_SLACK:
        return np.empty((0, 6))
    shoulder = math.asin(min(d4 / r, 1.0))
    psi = math.atan2(wy, wx)
    out = []
    for q1 in (psi + shoulder, psi + math.pi - shoulder) if shoulder < math.pi / 2 else (psi + shoulder,):
        s1, c1 = math.sin(q1), math.cos(q1)
        # z1 in flange coordinates: (X . z1, Y . z1, Z . z1) = (cos q6 sin q5, -sin q6 sin q5, cos q5)
        x_z1 = x0 * s1 - x1 * c1
        y_z1 = y0 * s1 - y1 * c1
        z_z1 = z0 * s1 - z1 * c1
        sin5 = math.hypot(x_z1, y_z1)  # |sin q5| without the rounding blow-up of acos near +-1
        singular = sin5 <= (_NEAR_WRIST_SINGULAR_SIN if near_singular else _WRIST_SINGULAR_SIN)
        wrists = []
        if not singular:
            wrists += [(math.atan2(sign * sin5, z_z1), math.atan2(-y_z1 * sign, x_z1 * sign)) for sign in (1.0, -1.0)]
        else:
            wrists.append(
                (
                    0.0 if z_z1 > 0 else math.pi,
                    _singular_wrist_q6(q6_if_singular, c1, s1, (wx, wy, wz), (x0, x1, x2), (y0, y1, y2)),
                )
            )
        for q5, q6 in wrists:
            s5, c5 = math.sin(q5), math.cos(q5)
            s6, c6 = math.sin(q6), math.cos(q6)
            x4x = c5 * (c6 * x0 - s6 * y0) - s5 * z0
            x4y = c5 * (c6 * x1 - s6 * y1) - s5 * z1
            x4z = c5 * (c6 * x2 - s6 * y2) - s5 * z2
            ox = wx + d5 * (s6 * x0 + c6 * y0)
            oy = wy + d5 * (s6 * x1 + c6 * y1)
            oz = wz + d5 * (s6 * x2 + c6 * y2)
            u, v = c1 * ox + s1 * oy, oz - d1
            q234 = math.atan2(x4z, c1 * x4x + s1 * x4y)
            c3 = (u * u + v * v - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if abs(c3) > 1.0 + _DOMAIN_SLACK:
                continue
            elbow = math.acos(max(-1.0, min(1.0, c3)))
            phi = math.atan2(v, u)
            for q3 in (elbow, -elbow) if elbow > 0.0 else (elbow,):
                q2 = phi - math.atan2(a3 * math.sin(q3), a2 + a3 * math.cos(q3))
                out.append((q1, q2, q3, q234 - q2 - q3, q5, q6))
    return np.array(out).reshape(-1, 6)


def _near_seed(q: np.ndarray, seed: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Per joint, the representative q + 2 pi k nearest the seed inside the limits; NaN if none.

    The nearest representative to the seed within [lower, upper] is the one nearest to the seed
    clipped into that interval, and it is one of the two representatives within pi of it.
    """
    lower, upper = limits
    anchor = np.minimum(np.maximum(seed, lower), upper)
    nearest = q - (2 * math.pi) * np.rint((q - anchor) / (2 * math.pi))
    # A solution exactly at a limit may come out a rounding error beyond it: accept and clamp.
    low, high = lower - _LIMIT_SLACK, upper + _LIMIT_SLACK
    inside = (nearest >= low) & (nearest <= high)
    if inside.all():
        return np.minimum(np.maximum(nearest, lower), upper)
    other = nearest - np.copysign(2 * math.pi, nearest - anchor)
    nearest = np.where(inside, nearest, other)
    inside = (nearest >= low) & (nearest <= high)
    return np.where(inside, np.minimum(np.maximum(nearest, lower), upper), np.nan)


def _polish(q: np.ndarray, flange: np.ndarray, steps: int = 4) -> np.ndarray:
    """A few Newton steps of q towards a nearby flange pose (small-angle orientation error)."""
    q = q.copy()
    for _ in range(steps):
        T = _fk_batch(q)
        R_err = flange[:3, :3] @ T[:3, :3].T
        rot = 0.5 * np.array([R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0], R_err[1, 0] - R_err[0, 1]])
        J = jacobian(q)
        q += J.T @ np.linalg.solve(J @ J.T + 1e-12 * np.eye(6), np.concatenate([flange[:3, 3] - T[:3, 3], rot]))
    return q


# ||Ra - Rb||_F = 2 sqrt(2) sin(angle / 2): the rotation tolerance as a squared Frobenius norm.
_ROTATION_TOLERANCE_SQ = 8.0 * math.sin(IK_ROTATION_TOLERANCE / 2) ** 2
_POSITION_TOLERANCE_SQ = IK_POSITION_TOLERANCE**2
_POLISH_SQ = 1e-6  # candidates within about 1e-3 (m, rad) of the target are worth a Newton polish


def _squared_errors(T: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared position error and squared Frobenius rotation error of poses (..., 4, 4)."""
    d = T[..., :3, :] - target[:3, :]
    d *= d
    return d[..., 3].sum(axis=-1), d[..., :3].sum(axis=(-2, -1))


def _solve_all(flange: np.ndarray, seed: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Verified solutions (K, 6), each wrapped nearest the seed, within limits."""
    q = _verified(_ik_branches(flange, float(seed[5])), flange)
    if len(q) == 0:
        q = _verified(_ik_branches(flange, float(seed[5]), near_singular=True), flange)
    q = _near_seed(q, seed, limits)
    return q[~np.isnan(q).any(axis=1)]


def _verified(q: np.ndarray, flange: np.ndarray) -> np.ndarray:
    """The candidates that reproduce the flange pose (polished by Newton steps where nearly so)."""
    if len(q) == 0:
        return q
    pos_sq, rot_sq = _squared_errors(_fk_batch(q), flange)
    ok = (pos_sq < _POSITION_TOLERANCE_SQ) & (rot_sq < _ROTATION_TOLERANCE_SQ)
    if not ok.all():
        # Near singular configurations the closed form can miss the tolerance by a little: polish.
        for i in np.flatnonzero(~ok & (pos_sq < _POLISH_SQ) & (rot_sq < _POLISH_SQ)):
            q[i] = _polish(q[i], flange)
            pos, rot = _squared_errors(_fk_batch(q[i]), flange)
            ok[i] = pos < _POSITION_TOLERANCE_SQ and rot < _ROTATION_TOLERANCE_SQ
        q = q[ok]
    return q


def _flange_target(target: np.ndarray, tool: np.ndarray | None) -> np.ndarray:
    target = _as_transform(target, "target")
    return target if tool is None else target @ _inverse_transform(_as_transform(tool, "tool"))


def inverse_kinematics_all(
    target: np.ndarray,
    q_seed: np.ndarray,
    tool: np.ndarray | None = None,
    limits: np.ndarray | None = None,
) -> np.ndarray:
    """All IK solutions (K, 6), K in 0..8, for a TCP pose, sorted by distance to ``q_seed``.

    Every solution reproduces ``target`` by FK to 1e-6 m and 1e-6 rad, lies within ``limits``
    ((2, 6) [lower, upper], default ``JOINT_LIMITS``), and has each joint shifted by a multiple of
    2 pi to lie as near to the seed as the limits allow.
    """
    seed = _as_joints(q_seed, "q_seed")
    q = _solve_all(_flange_target(target, tool), seed, _as_limits(limits))
    return q[np.argsort(np.linalg.norm(q - seed, axis=1), kind="stable")]


def inverse_kinematics(
    target: np.ndarray,
    q_seed: np.ndarray,
    tool: np.ndarray | None = None,
    limits: np.ndarray | None = None,
) -> np.ndarray | None:
    """The IK solution (6,) for a TCP pose nearest ``q_seed`` (Euclidean joint distance); None if none.

    Closed form over the 8 UR branches, each verified by FK (1e-6 m, 1e-6 rad) and filtered by
    ``limits`` (default ``JOINT_LIMITS``); see ``inverse_kinematics_all``. At the wrist singularity
    (sin q5 = 0) the solutions form a continuum; the branches then keep q6 at the seed's value (or
    the nearest one the arm's reach allows), which need not give the member nearest the seed.
    """
    seed = _as_joints(q_seed, "q_seed")
    q = _solve_all(_flange_target(target, tool), seed, _as_limits(limits))
    if len(q) == 0:
        return None
    return q[int(np.argmin(np.linalg.norm(q - seed, axis=1)))]


def home_configuration(tcp_pose: np.ndarray, tool: np.ndarray | None = None) -> np.ndarray | None:
    """IK of a TCP pose on the elbow-up, wrist-down branch (seeded by ``ELBOW_UP_WRIST_DOWN_SEED``)."""
    return inverse_kinematics(tcp_pose, ELBOW_UP_WRIST_DOWN_SEED, tool)


# --- paths -------------------------------------------------------------------------------------
def _quintic(tau: np.ndarray) -> np.ndarray:
    return tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))


def _sample_times(duration: float, dt: float) -> np.ndarray:
    """Normalised times tau_k = k / N, k = 1..N, with N dt >= duration (the start is excluded)."""
    n = max(1, math.ceil(duration / dt - 1e-9))
    return np.arange(1, n + 1) / n


def joint_space_path(
    q_start: np.ndarray,
    q_goal: np.ndarray,
    dt: float,
    speed_scale: float = 1.0,
    acceleration_limits: np.ndarray | None = None,
) -> np.ndarray:
    """Joint targets (N, 6) every ``dt`` s from ``q_start`` (excluded) to ``q_goal`` (last row, exact).

    All joints follow one quintic time law s(t) (rest to rest, continuous acceleration), so they
    start and stop together; the duration is the shortest multiple of dt keeping every joint within
    ``speed_scale * JOINT_VELOCITY_LIMITS`` and ``acceleration_limits`` (default
    ``JOINT_ACCELERATION_LIMITS``, also scaled by ``speed_scale``). No 2 pi unwrapping is done.
    """
    start = _as_joints(q_start, "q_start")
    goal = _as_joints(q_goal, "q_goal")
    dt = check_positive("dt", dt)
    if check_positive("speed_scale", speed_scale) > 1:
        raise ValueError(f"speed_scale must be in (0, 1], got {speed_scale!r}")
    accel = JOINT_ACCELERATION_LIMITS if acceleration_limits is None else np.asarray(acceleration_limits, float)
    if accel.shape != (6,) or not np.all(np.isfinite(accel) & (accel > 0)):
        raise ValueError(f"acceleration_limits must be 6 finite values > 0, got {acceleration_limits!r}")
    for name, q in (("q_start", start), ("q_goal", goal)):
        if np.any(q < JOINT_LIMITS[0]) or np.any(q > JOINT_LIMITS[1]):
            raise ValueError(f"{name} must lie within the joint limits [-2pi, 2pi], got {q}")
    delta = goal - start
    distance = np.abs(delta)
    duration = max(
        float(np.max(_QUINTIC_PEAK_VELOCITY * distance / (speed_scale * JOINT_VELOCITY_LIMITS))),
        float(np.max(np.sqrt(_QUINTIC_PEAK_ACCELERATION * distance / (speed_scale * accel)))),
    )
    path = start + _quintic(_sample_times(duration, dt))[:, None] * delta
    path[-1] = goal
    return path


def cartesian_line_path(
    q_start: np.ndarray,
    pose_start: np.ndarray,
    pose_goal: np.ndarray,
    tool: np.ndarray | None,
    speed: float,
    dt: float,
    acceleration: float = 2.0,
    limits: np.ndarray | None = None,
) -> np.ndarray | None:
    """Joint targets (N, 6) every ``dt`` s moving the TCP on the straight line pose_start -> pose_goal.

    The orientation stays that of ``pose_start`` (``pose_goal`` must have the same one, within
    1e-6 rad). The position follows a quintic time law with peak speed ``speed`` (m/s) and peak
    acceleration at most ``acceleration`` (m/s^2). Each sample is solved by IK seeded with the
    previous solution (the first with ``q_start``); the start is excluded, the last row reaches
    ``pose_goal``. Returns None when a sample has no IK solution within ``limits``, or when
    consecutive samples (``q_start`` included) imply a joint speed above ``JOINT_VELOCITY_LIMITS``
    (a branch flip or a singularity on the way).
    """
    seed = _as_joints(q_start, "q_start")
    start = _as_transform(pose_start, "pose_start")
    goal = _as_transform(pose_goal, "pose_goal")
    speed = check_positive("speed", speed)
    dt = check_positive("dt", dt)
    acceleration = check_positive("acceleration", acceleration)
    limits = _as_limits(limits)
    if pose_error(start, goal)[1] > 1e-6:
        raise ValueError("pose_goal must have the orientation of pose_start (the TCP keeps a constant orientation)")
    flange_offset = np.eye(4) if tool is None else _inverse_transform(_as_transform(tool, "tool"))
    delta = goal[:3, 3] - start[:3, 3]
    length = float(np.linalg.norm(delta))
    duration = max(
        _QUINTIC_PEAK_VELOCITY * length / speed, math.sqrt(_QUINTIC_PEAK_ACCELERATION * length / acceleration)
    )
    s = _quintic(_sample_times(duration, dt))
    s[-1] = 1.0
    max_step = JOINT_VELOCITY_LIMITS * dt
    pose = start.copy()
    path = np.empty((len(s), 6))
    previous = seed
    for k, sk in enumerate(s):
        pose[:3, 3] = start[:3, 3] + sk * delta
        solutions = _solve_all(pose @ flange_offset, previous, limits)
        if len(solutions) == 0:
            return None
        q = solutions[int(np.argmin(np.linalg.norm(solutions - previous, axis=1)))]
        if np.any(np.abs(q - previous) > max_step):
            return None
        path[k] = previous = q
    return path
