"""Mesh scenes: a mesh file (OBJ/PLY/GLB/...) → one oriented box per connected component (trimesh).

The paper approximates the reconstructed chairs, beds and walls by boxes; here each connected
component of the mesh becomes its minimum-volume oriented bounding box. ``up="y"`` turns a Y-up
mesh (common for OBJ/GLB exports) into the project's Z-up frame (x stays, y → z, z → −y).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmlabel.errors import InputError
from wmlabel.scene.model import Box, Scene

_Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def scene_from_mesh(
    path: str | Path,
    up: str = "z",
    frame: str = "robot",
    min_size_m: float = 0.01,
    scale: float = 1.0,
    name: str | None = None,
) -> Scene:
    """Boxes of the connected components of the mesh at ``path``; components whose box is smaller
    than ``min_size_m`` along every axis are dropped (reconstruction crumbs). ``scale`` multiplies
    the mesh's units (e.g. 0.01 for centimetres)."""
    import trimesh

    from wmlabel.rotations import quat_from_matrix

    path = Path(path)
    up = str(up).lower()
    if up not in ("z", "y"):
        raise InputError(f"mesh option up must be 'z' or 'y', got '{up}'", path)
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise InputError(
            f"not a readable mesh ({type(exc).__name__}: {str(exc).splitlines()[0][:120] if str(exc) else ''})", path
        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("mesh has no faces", path)
    verts = np.asarray(mesh.vertices, dtype=np.float64) * float(scale)
    if up == "y":
        verts = verts @ _Y_UP_TO_Z_UP.T
    mesh = trimesh.Trimesh(vertices=verts, faces=mesh.faces, process=True)
    boxes = []
    for i, comp in enumerate(mesh.split(only_watertight=False)):
        if len(comp.vertices) < 4:
            continue
        try:
            obb = comp.bounding_box_oriented
        except Exception:
            obb = comp.bounding_box
        extents = np.asarray(obb.primitive.extents, dtype=np.float64)
        if np.all(extents < min_size_m):
            continue
        T = np.asarray(obb.primitive.transform, dtype=np.float64)
        R = T[:3, :3]
        if np.linalg.det(R) < 0:  # keep a proper rotation
            R = R.copy()
            R[:, 2] *= -1
        half = np.maximum(extents / 2.0, min_size_m / 2.0)  # a flat component still gets thickness
        boxes.append(
            Box(
                name=f"part{i}",
                center_m=T[:3, 3].tolist(),
                half_size_m=half.tolist(),
                quat_wxyz=quat_from_matrix(R).tolist(),
                kind="box",
            )
        )
    if not boxes:
        raise InputError(f"no component of the mesh is larger than {min_size_m} m", path)
    return Scene(
        name=name or path.stem,
        boxes=boxes,
        frame=frame,
        source={"mesh": str(path), "up": up, "scale": float(scale), "min_size_m": float(min_size_m)},
    )
