"""Triangle-mesh building blocks for the synthetic scenes.

A scene is a list of :class:`Part` objects. Each part becomes one geometry in an Open3D
``RaycastingScene``, so the geometry id of a ray hit says which part (disc surface, rim band,
petals, ...) a pixel sees. All coordinates are millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Part",
    "grid_triangles",
    "rotation_about_axis",
    "frame_from_axis",
    "vertex_normals",
]


@dataclass(frozen=True)
class Part:
    """One rigid piece of the scene, in world millimetres.

    Attributes
    ----------
    name : str
        Part name (``"disc"``, ``"band"``, ``"petals"``, ...); unique within a scene.
    vertices : ndarray, shape (N, 3), float64
        Vertex positions in mm.
    triangles : ndarray, shape (M, 3), int64
        Vertex indices of each triangle.
    colors : ndarray, shape (N, 3), float32
        Linear albedo per vertex in [0, 1].
    uv : ndarray, shape (N, 2), float32
        Texture parameters per vertex (their meaning depends on ``material``).
    material : str
        Texture/shading model used by the renderer.
    """

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    colors: np.ndarray
    uv: np.ndarray
    material: str

    def transformed(self, rotation: np.ndarray, translation: np.ndarray) -> Part:
        """Return the part with vertices mapped by ``x -> rotation @ x + translation``.

        Parameters
        ----------
        rotation : ndarray, shape (3, 3)
        translation : ndarray, shape (3,), mm
        """
        v = self.vertices @ np.asarray(rotation, dtype=np.float64).T + np.asarray(translation, dtype=np.float64)
        return Part(self.name, v, self.triangles, self.colors, self.uv, self.material)

    @staticmethod
    def concatenate(name: str, parts: list[Part], material: str | None = None) -> Part:
        """Merge several parts into one (triangle indices re-offset)."""
        verts, tris, cols, uvs = [], [], [], []
        offset = 0
        for p in parts:
            verts.append(p.vertices)
            tris.append(p.triangles + offset)
            cols.append(p.colors)
            uvs.append(p.uv)
            offset += len(p.vertices)
        return Part(
            name,
            np.concatenate(verts),
            np.concatenate(tris),
            np.concatenate(cols).astype(np.float32),
            np.concatenate(uvs).astype(np.float32),
            material if material is not None else parts[0].material,
        )


def grid_triangles(n_u: int, n_v: int, *, wrap_u: bool = False) -> np.ndarray:
    """Triangles of a regular (n_u, n_v) vertex grid stored row-major (index = i * n_v + j).

    Parameters
    ----------
    n_u, n_v : int
        Number of vertices along u (rows) and v (columns).
    wrap_u : bool
        Connect the last row back to the first (closed ring along u).

    Returns
    -------
    ndarray, shape (2 * (n_u - 1 + wrap_u) * (n_v - 1), 3), int64
    """
    rows = n_u if wrap_u else n_u - 1
    i, j = np.meshgrid(np.arange(rows), np.arange(n_v - 1), indexing="ij")
    i, j = i.ravel(), j.ravel()
    i1 = (i + 1) % n_u
    a = i * n_v + j
    b = i1 * n_v + j
    c = i1 * n_v + j + 1
    d = i * n_v + j + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def rotation_about_axis(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues rotation matrix, shape (3, 3), rotating by ``angle_rad`` about unit ``axis``."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle_rad) * kx + (1.0 - np.cos(angle_rad)) * (kx @ kx)


def frame_from_axis(axis: np.ndarray, roll_rad: float = 0.0) -> np.ndarray:
    """Rotation (3, 3) whose third column is ``axis`` (unit) and first column is rolled by ``roll_rad``.

    The first column starts as the horizontal direction perpendicular to ``axis`` (world z up)
    and is rotated about ``axis`` by ``roll_rad``.
    """
    n = np.asarray(axis, dtype=np.float64)
    n = n / np.linalg.norm(n)
    up = np.array([0.0, 0.0, 1.0])
    e1 = np.cross(up, n)
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross(np.array([1.0, 0.0, 0.0]), n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    e1r = c * e1 + s * e2
    e2r = -s * e1 + c * e2
    return np.stack([e1r, e2r, n], axis=1)


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, shape (N, 3), float64 (zero-area vertices get +z)."""
    v0 = vertices[triangles[:, 0]]
    fn = np.cross(vertices[triangles[:, 1]] - v0, vertices[triangles[:, 2]] - v0)
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, triangles[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    bad = length[:, 0] < 1e-12
    n[bad] = (0.0, 0.0, 1.0)
    length[bad] = 1.0
    return n / length
