"""Compact meshes for meshcat: each visual mesh file sent as one indexed, quantized binary
buffer geometry instead of the file's text (Collada/OBJ).

A mesh file is read with trimesh (its materials' colours become vertex colours), coincident
vertices merged and normals smoothed within creases (:func:`load_mesh_arrays`), its vertices
quantized to 16 bits over the mesh's bounding box, normals to 8 bits and colours to
8 bits per channel, and identical vertices merged. meshcat's browser side decodes the typed
arrays natively (msgpack extension types, three.js ``normalized`` attributes); the
dequantization (bounding-box centre and half-extent) is the mesh object's matrix. The error of
16-bit quantization is half-extent / 32767, about 10 µm on a 0.3 m link: far below a pixel.
"""

from __future__ import annotations

import functools
import os
import warnings

import numpy as np
import umsgpack

with warnings.catch_warnings():  # meshcat 0.3.2 imports the deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat.geometry as mg

__all__ = ["CompactMeshGeometry", "compact_mesh", "load_mesh_arrays"]

# msgpack extension codes of the typed arrays meshcat's viewer decodes
_EXT = {np.int8: 0x11, np.uint8: 0x12, np.int16: 0x13, np.uint16: 0x14, np.uint32: 0x16}
_TYPE = {
    np.int8: "Int8Array",
    np.uint8: "Uint8Array",
    np.int16: "Int16Array",
    np.uint16: "Uint16Array",
    np.uint32: "Uint32Array",
}


def _attribute(x: np.ndarray, item_size: int, *, normalized: bool) -> dict:
    kind = x.dtype.type
    return {
        "itemSize": item_size,
        "type": _TYPE[kind],
        "array": umsgpack.Ext(_EXT[kind], np.ascontiguousarray(x).tobytes()),
        "normalized": normalized,
    }


class CompactMeshGeometry(mg.Geometry):
    """An indexed triangle mesh lowered with quantized attributes.

    Args:
        vertices: (V, 3) positions (file units).
        faces: (F, 3) vertex indices.
        normals: (V, 3) unit vertex normals.
        colors: (V, 3) RGB in 0–1, or None (the material's colour applies).
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        normals: np.ndarray,
        colors: np.ndarray | None = None,
    ) -> None:
        super().__init__()
        vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        self.center = 0.5 * (lo + hi)
        self.half_extent = np.maximum(0.5 * (hi - lo), 1e-9)
        self.position = np.round((vertices - self.center) / self.half_extent * 32767).astype(
            np.int16
        )
        n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        self.normal = np.round(n * 127).astype(np.int8)
        self.color = (
            None
            if colors is None
            else np.round(np.clip(np.asarray(colors, dtype=np.float64), 0, 1) * 255).astype(
                np.uint8
            )
        )
        self.faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        self._merge()

    def _merge(self) -> None:
        """Merge vertices whose quantized position, normal and colour coincide."""
        parts = [self.position.view(np.uint16).astype(np.int64), self.normal.astype(np.int64)]
        if self.color is not None:
            parts.append(self.color.astype(np.int64))
        key = np.hstack(parts)
        _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inverse = inverse.reshape(-1)
        self.position, self.normal = self.position[first], self.normal[first]
        if self.color is not None:
            self.color = self.color[first]
        faces = inverse[self.faces]
        a, b, c = faces.T
        self.faces = faces[(a != b) & (b != c) & (a != c)]  # drop triangles collapsed to edges

    @property
    def vertices(self) -> np.ndarray:
        """The dequantized (V, 3) positions (what the browser draws), float64."""
        return self.center + self.position / 32767.0 * self.half_extent

    def intrinsic_transform(self) -> np.ndarray:
        """The dequantization, transposed: meshcat flattens it row-major into three.js's
        column-major ``matrix``."""
        T = np.diag([*self.half_extent, 1.0])
        T[:3, 3] = self.center
        return T.T

    def lower(self, object_data: dict) -> dict:
        index_type = np.uint16 if len(self.position) <= 65535 else np.uint32
        attributes = {
            "position": _attribute(self.position, 3, normalized=True),
            "normal": _attribute(self.normal, 3, normalized=True),
        }
        if self.color is not None:
            attributes["color"] = _attribute(self.color, 3, normalized=True)
        return {
            "uuid": self.uuid,
            "type": "BufferGeometry",
            "data": {
                "attributes": attributes,
                "index": _attribute(self.faces.astype(index_type), 1, normalized=False),
            },
        }


def _part_color(mesh) -> np.ndarray | None:
    """One RGB colour (0–1) for a mesh part: its material's main colour, the mean of its
    texture or vertex colours, or None when the file gives none."""
    visual = mesh.visual
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            material = getattr(visual, "material", None)
            if material is not None and getattr(material, "image", None) is None:
                rgba = np.asarray(material.main_color, dtype=np.float64).reshape(-1)
            elif hasattr(visual, "to_color"):  # textured: the texture's mean colour
                rgba = np.asarray(visual.to_color().vertex_colors, dtype=np.float64).mean(axis=0)
            elif getattr(visual, "kind", None) is not None:
                rgba = np.asarray(visual.vertex_colors, dtype=np.float64).mean(axis=0)
            else:
                return None
        except Exception:  # an unreadable texture: the URDF's colour applies
            return None
    return rgba[:3] / 255.0


@functools.lru_cache(maxsize=64)
def load_mesh_arrays(
    path: str, mtime: float, crease_angle: float = 30.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """(vertices, faces, normals, colors or None) of the mesh file ``path``: all parts of its
    scene with their scene transforms applied, coincident vertices merged and normals smoothed
    across edges sharper than ``crease_angle`` degrees only (hard CAD edges stay hard). A part
    gets one colour (its material's, or its texture's mean). Cached per file version."""
    import trimesh

    scene = trimesh.load_scene(path, process=False)
    parts = [m for m in scene.dump(concatenate=False) if isinstance(m, trimesh.Trimesh)]
    parts = [m for m in parts if len(m.faces)]
    if not parts:
        raise ValueError(f"no triangles in {path}")
    vertices, faces, normals, colors, offset = [], [], [], [], 0
    for part in parts:
        color = _part_color(part)
        mesh = trimesh.Trimesh(part.vertices, part.faces, process=False)
        mesh.merge_vertices(merge_tex=True, merge_norm=True)
        mesh = trimesh.graph.smooth_shade(mesh, angle=np.radians(crease_angle), facet_minarea=None)
        vertices.append(np.asarray(mesh.vertices, dtype=np.float64))
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        normals.append(np.asarray(mesh.vertex_normals, dtype=np.float64))
        colors.append(np.tile(np.nan if color is None else color, (len(mesh.vertices), 1)))
        offset += len(mesh.vertices)
    color = np.vstack(colors)
    if np.isnan(color).all():
        return np.vstack(vertices), np.vstack(faces), np.vstack(normals), None
    color[np.isnan(color)] = 0.75
    return np.vstack(vertices), np.vstack(faces), np.vstack(normals), color


def compact_mesh(path: str | os.PathLike) -> CompactMeshGeometry:
    """A :class:`CompactMeshGeometry` of the mesh file ``path`` (any format trimesh reads).

    Raises:
        ValueError, OSError: the file is missing, unreadable or has no triangles.
    """
    path = os.fspath(path)
    vertices, faces, normals, colors = load_mesh_arrays(path, os.path.getmtime(path))
    return CompactMeshGeometry(vertices, faces, normals, colors)
