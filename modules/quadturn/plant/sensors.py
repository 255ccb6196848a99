"""Trunk attitude from DART's FreeJoint coordinates, in the paper's Fig. 3a convention.

DART 6.20's FreeJoint positions are ``(rx, ry, rz, x, y, z)``: a rotation vector (axis·angle) and the trunk origin in
the world; its velocities are ``(omega, v)``: angular velocity and origin velocity, both in world coordinates
(measured, see tests). The attitude is reported as Z-Y-X Euler angles, R = Rz(yaw) Ry(pitch) Rx(roll), right-hand
rule: +roll lowers the right side, +pitch lowers the nose, +yaw turns left. Scalar ``math`` is used throughout: on
3-vectors it is several times faster than numpy.
"""

from __future__ import annotations

import math


def rotation_from_rotvec(rx: float, ry: float, rz: float) -> tuple[float, ...]:
    """Row-major 3x3 rotation matrix of a rotation vector (Rodrigues)."""
    th2 = rx * rx + ry * ry + rz * rz
    if th2 < 1e-16:
        return (1.0, -rz, ry, rz, 1.0, -rx, -ry, rx, 1.0)
    th = math.sqrt(th2)
    s, c = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    return (
        1.0 - c * (ry * ry + rz * rz), c * rx * ry - s * rz, c * rx * rz + s * ry,
        c * rx * ry + s * rz, 1.0 - c * (rx * rx + rz * rz), c * ry * rz - s * rx,
        c * rx * rz - s * ry, c * ry * rz + s * rx, 1.0 - c * (rx * rx + ry * ry),
    )


def rpy_from_rotvec(rx: float, ry: float, rz: float) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll, pitch, yaw) of a rotation vector; yaw in (-pi, pi], pitch in [-pi/2, pi/2].

    Right-hand rule about the world-aligned axes: +roll lowers the right side (rotation about +x), +pitch lowers
    the nose (about +y), +yaw turns to the left (about +z).
    """
    th2 = rx * rx + ry * ry + rz * rz
    if th2 < 1e-16:
        r00, r10, r20, r21, r22 = 1.0, rz, -ry, rx, 1.0
    else:
        th = math.sqrt(th2)
        s, c = math.sin(th) / th, (1.0 - math.cos(th)) / th2
        r00 = 1.0 - c * (ry * ry + rz * rz)
        r10 = c * rx * ry + s * rz
        r20 = c * rx * rz - s * ry
        r21 = c * ry * rz + s * rx
        r22 = 1.0 - c * (rx * rx + ry * ry)
    r20 = -1.0 if r20 < -1.0 else (1.0 if r20 > 1.0 else r20)
    return (math.atan2(r21, r22), -math.asin(r20), math.atan2(r10, r00))


def rpy_rates(pitch: float, yaw: float, wx: float, wy: float, wz: float) -> tuple[float, float, float]:
    """Time derivatives of (roll, pitch, yaw) from the world angular velocity (singular at pitch = ±pi/2).

    From omega = yaw' e_z + pitch' Rz e_y + roll' Rz Ry e_x.
    """
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp = math.cos(pitch)
    if abs(cp) < 1e-9:
        cp = math.copysign(1e-9, cp)
    droll = (cy * wx + sy * wy) / cp
    return (droll, -sy * wx + cy * wy, wz + math.sin(pitch) * droll)


def rotvec_from_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Rotation vector of R = Rz(yaw) Ry(pitch) Rx(roll) (used to place the trunk)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    w = cy * cp * cr + sy * sp * sr
    x = cy * cp * sr - sy * sp * cr
    y = cy * sp * cr + sy * cp * sr
    z = sy * cp * cr - cy * sp * sr
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        return (2 * x, 2 * y, 2 * z)
    ang = 2 * math.atan2(n, w)
    return (x / n * ang, y / n * ang, z / n * ang)
