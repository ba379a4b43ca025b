"""Attitude helpers: quaternions [x, y, z, w] (Hamilton, active, body -> rig), rotation vectors, roll-pitch-yaw.

Conventions (REP 103): ``R`` maps body-frame vectors into the rig frame, ``v_rig = R @ v_body``.
Roll-pitch-yaw are the fixed-axis X-Y-Z angles of REP 103: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
For small angles roll/pitch/yaw equal the rotation vector components, which is how the paper's Table 3
angle rows (d thX, d thY, d thZ) are read here.

The scalar functions (``*_s``) take and return Python floats (the hot loop: a numpy call per operation would
cost more than the arithmetic); the array functions (``*_a``) do the same operations on (N,) arrays (the batch).
"""
from __future__ import annotations

import math

import numpy as np


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternion [x, y, z, w] -> 3x3 rotation matrix (body -> rig)."""
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a (x) b of [x, y, z, w] quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (= inverse for a unit quaternion)."""
    return np.array([-q[0], -q[1], -q[2], q[3]], dtype=float)


def rotvec_from_quat_s(qx: float, qy: float, qz: float, qw: float) -> tuple[float, float, float]:
    """Rotation vector (axis * angle, rad, |angle| <= pi) of a unit quaternion; Python floats."""
    if qw < 0.0:  # q and -q are the same rotation; take the one with the principal angle
        qx, qy, qz, qw = -qx, -qy, -qz, -qw
    s = math.sqrt(qx * qx + qy * qy + qz * qz)
    if s < 1e-8:
        # 2*atan2(s, w)/s = (2/w) * (1 - s^2/(3 w^2) + ...); the s^2 term is below 1e-16 relative here
        f = 2.0 / qw
    else:
        f = 2.0 * math.atan2(s, qw) / s
    return qx * f, qy * f, qz * f


def rotvec_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of a unit quaternion [x, y, z, w]."""
    return np.array(rotvec_from_quat_s(*(float(v) for v in q)))


def quat_from_rotvec(r: np.ndarray) -> np.ndarray:
    """Unit quaternion [x, y, z, w] of a rotation vector (3,) rad."""
    r = np.asarray(r, dtype=float)
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.array([0.5 * r[0], 0.5 * r[1], 0.5 * r[2], 1.0]) / math.sqrt(1.0 + 0.25 * angle * angle)
    axis = r / angle
    return np.array([*(axis * math.sin(0.5 * angle)), math.cos(0.5 * angle)])


def _quat_from_rpy(roll, pitch, yaw, cos, sin) -> tuple:
    cr, sr = cos(0.5 * roll), sin(0.5 * roll)
    cp, sp = cos(0.5 * pitch), sin(0.5 * pitch)
    cy, sy = cos(0.5 * yaw), sin(0.5 * yaw)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def quat_from_rpy_s(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Quaternion [x, y, z, w] of R = Rz(yaw) Ry(pitch) Rx(roll); Python floats."""
    return _quat_from_rpy(roll, pitch, yaw, math.cos, math.sin)


def quat_from_rpy_a(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, ...]:
    """:func:`quat_from_rpy_s` on (N,) arrays, the same operations."""
    return _quat_from_rpy(roll, pitch, yaw, np.cos, np.sin)


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion (4,) [x, y, z, w] of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return np.array(quat_from_rpy_s(roll, pitch, yaw))


def rpy_from_quat_s(qx: float, qy: float, qz: float, qw: float) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad) of a unit quaternion; Python floats."""
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sp = 2.0 * (qw * qy - qz * qx)
    pitch = math.asin(1.0 if sp > 1.0 else (max(sp, -1.0)))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def vatan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """math.atan2 element-wise: bit-equal to the scalar functions, unlike numpy's SIMD arctan2 (AVX-512)."""
    return np.fromiter(map(math.atan2, y.tolist(), x.tolist()), float, y.size)


def vasin(x: np.ndarray) -> np.ndarray:
    """math.asin element-wise (see :func:`vatan2`)."""
    return np.fromiter(map(math.asin, x.tolist()), float, x.size)


def rpy_from_quat_a(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> tuple[np.ndarray, ...]:
    """:func:`rpy_from_quat_s` on (N,) arrays, the same operations."""
    roll = vatan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sp = 2.0 * (qw * qy - qz * qx)
    pitch = vasin(np.minimum(np.maximum(sp, -1.0), 1.0))
    yaw = vatan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def rpy_from_quat(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (3,) rad of a unit quaternion [x, y, z, w]."""
    return np.array(rpy_from_quat_s(*(float(v) for v in q)))


def matrix_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for an array (..., 3) of angles; returns (..., 3, 3)."""
    rpy = np.asarray(rpy, dtype=float)
    r, p, y = rpy[..., 0], rpy[..., 1], rpy[..., 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    out = np.empty(rpy.shape[:-1] + (3, 3))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = cy * sp * sr - sy * cr
    out[..., 0, 2] = cy * sp * cr + sy * sr
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = sy * sp * sr + cy * cr
    out[..., 1, 2] = sy * sp * cr - cy * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out
