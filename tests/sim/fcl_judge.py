"""python-fcl as the judge of the clearance: the arm's capsules and the scene's boxes as fcl objects, and a
brute-force sampled distance where fcl's GJK strays."""

from __future__ import annotations

import fcl
import numpy as np

from assistive_arm_gym.sim.scene import Box


def fcl_capsule(a: np.ndarray, b: np.ndarray, radius: float) -> fcl.CollisionObject:
    """The capsule (or, of length zero, the sphere) ``a -> b`` of ``radius`` as a python-fcl object."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    if length < 1e-12:
        return fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(np.eye(3), a))
    z = axis / length
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return fcl.CollisionObject(fcl.Capsule(radius, length), fcl.Transform(np.column_stack([x, np.cross(z, x), z]), (a + b) / 2))


def fcl_box(box: Box) -> fcl.CollisionObject:
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    return fcl.CollisionObject(
        fcl.Box(*box.size), fcl.Transform(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array(box.center))
    )


def fcl_distance(capsule: fcl.CollisionObject, box: fcl.CollisionObject) -> float:
    """python-fcl's signed distance between two objects."""
    return fcl.distance(capsule, box, fcl.DistanceRequest(enable_signed_distance=True), fcl.DistanceResult())


def sampled_distance(a: np.ndarray, b: np.ndarray, radius: float, box: Box, points: int = 20001) -> float:
    """The signed distance by brute force: ``points`` points along the segment, each against the box."""
    x = a[:, None] + np.linspace(0.0, 1.0, points)[None] * (b - a)[:, None]
    rel = x - np.array(box.center)[:, None]
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    local = np.stack([c * rel[0] + s * rel[1], c * rel[1] - s * rel[0], rel[2]])
    h = box.half[:, None]
    outside = np.sqrt(np.square(local - np.clip(local, -h, h)).sum(axis=0)).min()
    return (outside if outside > 0 else (np.abs(local) - h).max(axis=0).min()) - radius
