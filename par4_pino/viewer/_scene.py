"""Scene pieces meshcat 0.3.2 lacks as Python classes: text labels, planes, error bars.

meshcat's browser side draws a ``"_text"`` texture onto a 256 × 256 canvas (one centred
line, the font shrunk to fit); a plane textured with it is a text label that renders in the
live page and in an exported page alike.
"""

from __future__ import annotations

import math

import meshcat.geometry as mg
import numpy as np


class TextTexture(mg.Texture):
    """meshcat's canvas text texture: one line, centred, black on transparent."""

    def __init__(self, text: str, font_size: int = 64, font_face: str = "sans-serif"):
        super().__init__()
        self.fields = {"text": str(text), "font_size": int(font_size), "font_face": font_face}

    def lower(self, object_data):
        return {"uuid": self.uuid, "type": "_text", **self.fields}


class Plane(mg.Geometry):
    """A ``width`` × ``height`` rectangle in its local xy-plane [m]."""

    def __init__(self, width: float, height: float):
        super().__init__()
        self.fields = {"width": float(width), "height": float(height)}

    def lower(self, object_data):
        segments = {"widthSegments": 1, "heightSegments": 1}
        return {"uuid": self.uuid, "type": "PlaneGeometry", **self.fields, **segments}


def text_label(text: str, size: float, font_size: int = 64) -> mg.Mesh:
    """A square label of side ``size`` [m] showing ``text`` (visible from both sides)."""
    material = mg.MeshBasicMaterial(
        map=TextTexture(text, font_size),
        transparent=True,
        color=0xFFFFFF,
        side=2,
        depthWrite=False,
    )
    return mg.Mesh(Plane(size, size), material)


def translation(x: float, y: float, z: float) -> np.ndarray:
    """Homogeneous 4 × 4 translation."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def facing(position, yaw: float, *, upright: bool = False) -> np.ndarray:
    """A pose at ``position`` turned by ``yaw`` about z [rad]; ``upright`` stands a plane up.

    An upright plane (local xy) is turned into the vertical plane whose normal is the local
    −y axis of the yawed frame, so it faces a viewer looking along +y after the yaw.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R = Rz @ np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]) if upright else Rz
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = position
    return T


def polyline(points: np.ndarray, color: int) -> mg.Line:
    """A line through ``points`` (M, 3) [m] (one pixel wide in WebGL)."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float32).T)
    return mg.Line(mg.PointsGeometry(pts), mg.LineBasicMaterial(color=color))


def tube(points: np.ndarray, radius: float, sides: int = 8) -> mg.TriangularMeshGeometry:
    """A tube of ``radius`` [m] around the polyline ``points`` (M, 3), M >= 2.

    Each ring lies in the plane normal to the local tangent; ring frames are propagated
    along the line (parallel transport), so the tube does not twist.
    """
    p = np.asarray(points, dtype=float)
    d = np.diff(p, axis=0)
    keep = np.concatenate([[True], np.linalg.norm(d, axis=1) > 1e-12])
    p = p[keep]
    if len(p) < 2:
        p = np.vstack([p[0], p[0] + (0.0, 0.0, 1e-6)])
    seg = np.diff(p, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    tang = np.vstack([seg[0], seg[:-1] + seg[1:], seg[-1]])
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-12)
    ref = np.array([0.0, 0.0, 1.0]) if abs(tang[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    n = np.cross(tang[0], ref)
    n /= np.linalg.norm(n)
    angles = 2.0 * np.pi * np.arange(sides) / sides
    rings = []
    for k, tk in enumerate(tang):
        if k:
            n = n - np.dot(n, tk) * tk
            n /= max(np.linalg.norm(n), 1e-12)
        b = np.cross(tk, n)
        rings.append(p[k] + radius * (np.outer(np.cos(angles), n) + np.outer(np.sin(angles), b)))
    vertices = np.vstack(rings)
    faces = []
    for k in range(len(p) - 1):
        for j in range(sides):
            a0, a1 = k * sides + j, k * sides + (j + 1) % sides
            b0, b1 = a0 + sides, a1 + sides
            faces += [(a0, a1, b1), (a0, b1, b0)]
    return mg.TriangularMeshGeometry(vertices, np.array(faces, dtype=np.uint32))
