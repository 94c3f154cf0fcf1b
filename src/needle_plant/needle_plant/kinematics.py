"""Exact kinematics of a bevel-tip needle: the nonholonomic unicycle on SE(3).

The tip frame g = (R, p) obeys Rucker eq. (1) (Webster et al. 2006):

    p_dot = R [0, 0, u1]^T
    R_dot = R [[0, -u2, 0], [u2, 0, -k u1], [0, k u1, 0]]

i.e. a body twist with linear velocity (0, 0, u1) and angular velocity
(k u1, 0, u2). For inputs held constant over a step the solution is closed form
(Rucker eq. 7-9); :func:`step_exact` evaluates it without any numerical
integration error, also as q*dt -> 0 where the printed form is 0/0.

Fallahi eq. (1) writes the same model in Kallem-Cowan angles q = [x, y, z,
alpha, beta, gamma] with R = Rx(alpha) Ry(beta) Rz(gamma) (successive rotations
about the fixed axes); :func:`rotation_from_angles` and
:func:`angles_from_rotation` convert between the two, and
:func:`fallahi_rates` is the right-hand side of Fallahi eq. (1).

Units: metres, radians, seconds; k in 1/m, u1 in m/s, u2 in rad/s.
All functions broadcast over leading dimensions, so one call can advance a
batch of independent needles (used by the Rucker bound study).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_plant.errors import KinematicsError

__all__ = [
    'angles_from_rotation',
    'body_twist',
    'error_step',
    'fallahi_rates',
    'finite_vector3',
    'pose_arrays',
    'quaternion_from_rotation',
    'rotation_from_angles',
    'rotation_from_quaternion',
    'rucker_rates',
    'step_exact',
    'unicycle_increment',
]

# Below this |theta| the trigonometric ratios are replaced by their Taylor
# series; at 1e-3 the truncation error of the series (theta^6 terms) is ~1e-20.
_SERIES_THETA = 1e-3


def finite_vector3(name: str, value: ArrayLike, *, error: type[Exception]) -> NDArray[np.float64]:
    """`value` as a float array of shape (3,) with finite entries (a position [m], a velocity
    [m/s], a direction), else the caller's `error` naming `name` and what is wrong."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise error(f'{name} must have shape (3,), got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise error(f'{name} must be finite, got {arr.tolist()}')
    return arr


def pose_arrays(
    R: ArrayLike | None,
    p: ArrayLike | None,
    *,
    error: type[Exception],
    names: tuple[str, str] = ('R', 'p'),
    finite: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A tip pose given at an API boundary, checked: (R (3, 3), p (3,) [m]) as new float arrays.

    Args:
        R, p: orientation and position; None stands for the identity / the origin.
        error: the caller's exception class, raised with a message naming the array.
        names: what the caller calls R and p (its argument names).
        finite: also refuse non-finite entries.
    """
    r_name, p_name = names
    R_arr = np.eye(3) if R is None else np.array(R, dtype=float)
    p_arr = np.zeros(3) if p is None else np.array(p, dtype=float)
    if R_arr.shape != (3, 3):
        raise error(f'{r_name} must have shape (3, 3), got {R_arr.shape}')
    if p_arr.shape != (3,):
        raise error(f'{p_name} must have shape (3,), got {p_arr.shape}')
    if finite and not (np.all(np.isfinite(R_arr)) and np.all(np.isfinite(p_arr))):
        raise error(f'{r_name} and {p_name} must be finite')
    return R_arr, p_arr


def _ratios(theta: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
    """Return sin(t)/t, (1-cos t)/t^2 and (t-sin t)/t^3, accurate for all t."""
    theta = np.asarray(theta, dtype=float)
    t2 = theta * theta
    small = np.abs(theta) < _SERIES_THETA
    safe = np.where(small, 1.0, theta)
    with np.errstate(invalid='ignore', divide='ignore'):
        a = np.where(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0, np.sin(safe) / safe)
        b = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - np.cos(safe)) / (safe * safe))
        c = np.where(
            small,
            1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0,
            (safe - np.sin(safe)) / (safe * safe * safe),
        )
    return a, b, c


def unicycle_increment(
    u1: ArrayLike, u2: ArrayLike, k: ArrayLike, dt: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Relative motion (R*, p*) over dt from R = I, p = 0 (Rucker eq. 8, 9).

    Written with theta = q dt and the ratios sin(theta)/theta,
    (1 - cos theta)/theta^2 and (theta - sin theta)/theta^3, which is the same
    expression as eq. (8) with S = sin(q t), C = cos(q t), V = C - 1, but stays
    finite and exact when q dt -> 0.

    Returns:
        R_star with shape (..., 3, 3) and p_star with shape (..., 3).
    """
    u1, u2, k, dt = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (u1, u2, k, dt)))
    wx = k * u1  # body angular velocity about x: the bevel's bending rate
    q = np.sqrt(wx * wx + u2 * u2)  # Rucker eq. (9)
    theta = q * dt
    a, b, c = _ratios(theta)
    t2b = dt * dt * b
    ta = dt * a
    t3c = dt * dt * dt * c
    R = np.empty((*u1.shape, 3, 3))
    # Rucker eq. (8), R*: 1 + u2^2 V/q^2 = 1 - u2^2 t^2 b, u2 S/q = u2 t a, ...
    R[..., 0, 0] = 1.0 - u2 * u2 * t2b
    R[..., 0, 1] = -u2 * ta
    R[..., 0, 2] = wx * u2 * t2b
    R[..., 1, 0] = u2 * ta
    R[..., 1, 1] = 1.0 - q * q * t2b  # C = cos(q t)
    R[..., 1, 2] = -wx * ta
    R[..., 2, 0] = wx * u2 * t2b
    R[..., 2, 1] = wx * ta
    R[..., 2, 2] = 1.0 - wx * wx * t2b
    p = np.empty((*u1.shape, 3))
    # Rucker eq. (8), p*: -k u1^2 u2 (S - q t)/q^3, k u1^2 V/q^2, (k^2 u1^3 S + u2^2 u1 q t)/q^3
    p[..., 0] = wx * u1 * u2 * t3c
    p[..., 1] = -wx * u1 * t2b
    p[..., 2] = u1 * dt - wx * wx * u1 * t3c
    return R, p


def step_exact(
    R: ArrayLike, p: ArrayLike, u1: ArrayLike, u2: ArrayLike, k: ArrayLike, dt: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Advance the tip pose over dt with constant inputs, exactly (Rucker eq. 7).

    Args:
        R: tip orientation in the tissue frame, shape (..., 3, 3).
        p: tip position in the tissue frame [m], shape (..., 3).
        u1: insertion speed [m/s].
        u2: axial rotation speed [rad/s].
        k: path curvature [1/m], >= 0.
        dt: step [s], >= 0.

    Returns:
        (R_new, p_new): g(dt) = g(0) g*(dt), i.e. R_new = R R*, p_new = R p* + p.
        (Eq. (7) as scanned reads R(t) p*(t); composing on SE(3) gives R(0) p*,
        which is what the ODE test confirms.)
    """
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise KinematicsError(f'R must have shape (..., 3, 3), got {R.shape}')
    if p.shape[-1:] != (3,):
        raise KinematicsError(f'p must have shape (..., 3), got {p.shape}')
    if np.any(np.asarray(dt) < 0):
        raise KinematicsError(f'dt must be >= 0 s, got {dt!s}')
    Rs, ps = unicycle_increment(u1, u2, k, dt)
    R_new = R @ Rs
    p_new = np.einsum('...ij,...j->...i', R, ps) + p
    return R_new, p_new


def error_step(
    e: ArrayLike, u1: ArrayLike, u2: ArrayLike, k: ArrayLike, dt: ArrayLike
) -> NDArray[np.float64]:
    """Advance the tip-frame target error e = R^T (p_d - p) over dt (Rucker eq. 7, third line).

    e(dt) = R*^T (e(0) - p*), exact for constant inputs and a fixed target.

    Args:
        e: error in the tip frame [m], shape (..., 3).
    """
    e = np.asarray(e, dtype=float)
    if e.shape[-1:] != (3,):
        raise KinematicsError(f'e must have shape (..., 3), got {e.shape}')
    Rs, ps = unicycle_increment(u1, u2, k, dt)
    return np.einsum('...ji,...j->...i', Rs, e - ps)


def body_twist(u1: float, u2: float, k: float) -> tuple[NDArray, NDArray]:
    """Body linear and angular velocity (v, w) of Rucker eq. (1)."""
    return np.array([0.0, 0.0, u1]), np.array([k * u1, 0.0, u2])


def rucker_rates(R: NDArray, u1: float, u2: float, k: float) -> tuple[NDArray, NDArray]:
    """Right-hand side of Rucker eq. (1): (R_dot, p_dot)."""
    hat = np.array([[0.0, -u2, 0.0], [u2, 0.0, -k * u1], [0.0, k * u1, 0.0]])
    return R @ hat, R @ np.array([0.0, 0.0, u1])


def _rx(a: NDArray) -> NDArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


def _ry(a: NDArray) -> NDArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def _rz(a: NDArray) -> NDArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def rotation_from_angles(alpha: ArrayLike, beta: ArrayLike, gamma: ArrayLike) -> NDArray:
    """R = Rx(alpha) Ry(beta) Rz(gamma): yaw, pitch, roll of Fallahi eq. (1)."""
    alpha, beta, gamma = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (alpha, beta, gamma))
    )
    return _rx(alpha) @ _ry(beta) @ _rz(gamma)


def angles_from_rotation(R: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """Inverse of :func:`rotation_from_angles`, with beta in [-pi/2, pi/2].

    Defined on Fallahi's domain U (beta != +-pi/2, where alpha and gamma are
    not separable).
    """
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise KinematicsError(f'R must have shape (..., 3, 3), got {R.shape}')
    # Tip tangent R e_z = (sin b, -sin a cos b, cos a cos b); first row (cb cg, -cb sg, sb).
    alpha = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    beta = np.arctan2(R[..., 0, 2], np.hypot(R[..., 1, 2], R[..., 2, 2]))
    gamma = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return alpha, beta, gamma


def quaternion_from_rotation(R: ArrayLike) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (geometry_msgs order).

    Shepperd's method: the largest of 1 + trace and 1 + 2 R_ii - trace is taken as the pivot,
    so no square root of a small number is used. Plain floats (this runs for every pose
    message, where scipy's Rotation costs ~10x more per call).
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise KinematicsError(f'R must be a finite (3, 3) rotation, got shape {R.shape}')
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    trace = r00 + r11 + r22
    pivot = max(trace, r00, r11, r22)
    if pivot == trace:
        w = 0.5 * math.sqrt(max(1.0 + trace, 0.0))
        f = 0.25 / w
        x, y, z = (r21 - r12) * f, (r02 - r20) * f, (r10 - r01) * f
    elif pivot == r00:
        x = 0.5 * math.sqrt(max(1.0 + 2.0 * r00 - trace, 0.0))
        f = 0.25 / x
        w, y, z = (r21 - r12) * f, (r01 + r10) * f, (r02 + r20) * f
    elif pivot == r11:
        y = 0.5 * math.sqrt(max(1.0 + 2.0 * r11 - trace, 0.0))
        f = 0.25 / y
        w, x, z = (r02 - r20) * f, (r01 + r10) * f, (r12 + r21) * f
    else:
        z = 0.5 * math.sqrt(max(1.0 + 2.0 * r22 - trace, 0.0))
        f = 0.25 / z
        w, x, y = (r10 - r01) * f, (r02 + r20) * f, (r12 + r21) * f
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if w < 0.0:
        n = -n  # q and -q are the same rotation: keep w >= 0
    return x / n, y / n, z / n, w / n


def rotation_from_quaternion(x: float, y: float, z: float, w: float) -> NDArray[np.float64]:
    """Rotation matrix of a quaternion (x, y, z, w); refuses a zero or non-finite quaternion.

    Every consumer of a pose message converts with this function, and the in-process
    runner applies the same round trip, so graph and in-process see identical R.
    """
    x, y, z, w = float(x), float(y), float(z), float(w)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(n) and n > 1e-6):
        raise KinematicsError(f'quaternion must be finite and nonzero, got {[x, y, z, w]}')
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
            [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
            [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


def fallahi_rates(state: ArrayLike, v: float, u: float, k: float) -> NDArray[np.float64]:
    """Right-hand side of Fallahi eq. (1) for q = [x, y, z, alpha, beta, gamma]."""
    _, _, _, alpha, beta, gamma = np.asarray(state, dtype=float)
    return np.array(
        [
            v * np.sin(beta),  # Fallahi eq. (1a)
            -v * np.cos(beta) * np.sin(alpha),  # Fallahi eq. (1b)
            v * np.cos(alpha) * np.cos(beta),  # Fallahi eq. (1c)
            k * v * np.cos(gamma) / np.cos(beta),  # Fallahi eq. (1d)
            k * v * np.sin(gamma),  # Fallahi eq. (1e)
            -k * v * np.cos(gamma) * np.tan(beta) + u,  # Fallahi eq. (1f)
        ]
    )
