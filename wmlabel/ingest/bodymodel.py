"""Shape- and gender-aware rest skeletons from a real SMPL / SMPL-H / SMPL-X model file (smplx's layout).

Only the rest joints are taken from the model: ``J = J_regressor · (v_template + shapedirs · betas)``
(SMPL's shape blend, the first step of smplx's ``lbs``); posing is done by
:func:`wmlabel.ingest.skeleton.smpl_fk`, which follows smplx's joint chain exactly
(``tests/test_ingest.py`` checks both against ``smplx`` itself). For SMPL-H / SMPL-X, SMPL's hand
joints 22/23 are taken at the middle-finger base (``left/right_middle1``), the nearest equivalent.

Model files are downloaded from mirrors too, and ``smplx`` opens them with ``pickle.load`` /
``np.load`` with pickles allowed; here they are read through :mod:`wmlabel.safe_load` instead, so a
crafted model file cannot run code. :func:`choose_skeleton` picks a reader's skeleton: the body model's when a
model directory is given, else the bundled neutral one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmlabel.errors import InputError
from wmlabel.ingest.common import float_array
from wmlabel.ingest.skeleton import SMPL_JOINT_NAMES, Skeleton, neutral_skeleton
from wmlabel.log import warn
from wmlabel.safe_load import SparseMatrixState, load_npz, load_pickle, sparse_to_dense

# index of left/right middle1 in each model's joint list (hand root of SMPL's joints 22, 23)
_MIDDLE1 = {"smplh": (25, 40), "smplx": (28, 43)}
_FILE_PREFIX = {"smpl": "SMPL", "smplh": "SMPLH", "smplx": "SMPLX"}
# neutral-skeleton notices already shown: the same notice for every clip of a batch is said once per process
# (Python's own once-per-place filter forgets what it showed whenever a library enters ``catch_warnings``)
_announced: set[str] = set()


def find_model_file(body_model_dir: str | Path, model_type: str, gender: str) -> Path:
    """The model file for ``model_type`` / ``gender`` in ``body_model_dir`` (or its ``<model_type>/``
    sub-folder), falling back to the neutral model. Raises InputError listing what was looked for."""
    root = Path(body_model_dir)
    if root.is_file():
        return root
    tried = []
    for g in dict.fromkeys([gender.lower(), "neutral"]):
        for folder in (root / model_type, root):
            for ext in ("pkl", "npz"):
                p = folder / f"{_FILE_PREFIX[model_type]}_{g.upper()}.{ext}"
                tried.append(p.name)
                if p.is_file():
                    return p
    raise InputError(
        f"no {model_type} model file for gender '{gender}' (looked for {', '.join(sorted(set(tried)))})", root
    )


_NEEDED = ("v_template", "shapedirs", "J_regressor")


def load_model_arrays(path: Path) -> dict[str, np.ndarray]:
    """``v_template`` (V, 3), ``shapedirs`` (V, 3, S) and a dense ``J_regressor`` (J, V) of a body model
    file, read without running anything from it: ``.npz`` without pickle (object fields such as
    SMPL-X's ``joint2num`` are left unread), ``.pkl`` through the restricted unpickler (numpy arrays,
    plain containers and scipy CSC/CSR matrices as plain data; chumpy objects are refused)."""
    if path.suffix.lower() == ".npz":
        data, _ = load_npz(path, plain_fields=_NEEDED)
    else:
        try:
            data = load_pickle(path, sparse=True)
        except InputError as exc:
            hint = "; remove chumpy objects first (smplx's tools/clean_ch.py)" if "chumpy" in exc.problem else ""
            raise InputError(exc.problem + hint, path) from None
    if not isinstance(data, dict):
        raise InputError(f"holds a {type(data).__name__}, expected a dict of body model arrays", path)
    missing = [k for k in _NEEDED if k not in data]
    if missing:
        raise InputError(f"is not an SMPL-family model file: no {missing}", path)
    out = {}
    for key in _NEEDED:
        value = data[key]
        value = sparse_to_dense(value, key, path) if isinstance(value, SparseMatrixState) else value
        out[key] = float_array(value, key, path)
    V = len(out["v_template"])
    for key, shape in (("v_template", (V, 3)), ("shapedirs", (V, 3, None)), ("J_regressor", (None, V))):
        arr = out[key]
        if arr.ndim != len(shape) or any(w is not None and n != w for n, w in zip(arr.shape, shape, strict=True)):
            raise InputError(f"field '{key}' has shape {arr.shape}, expected {shape} (None: any)", path)
    if len(out["J_regressor"]) < 24:
        raise InputError(f"field 'J_regressor' has {len(out['J_regressor'])} joints, fewer than SMPL's 24", path)
    return out


def skeleton_from_body_model(body_model_dir: str | Path, model_type: str, gender: str, betas: np.ndarray) -> Skeleton:
    """Rest skeleton of a subject with shape ``betas`` from a real body model:
    ``v = v_template + shapedirs · β`` (the first min(S, len β) shape components), ``J = J_regressor · v``."""
    path = find_model_file(body_model_dir, model_type, gender)
    m = load_model_arrays(path)
    betas = np.asarray(betas, dtype=np.float64).reshape(-1)
    n = min(m["shapedirs"].shape[-1], len(betas))
    v = m["v_template"] + m["shapedirs"][:, :, :n] @ betas[:n]
    J = m["J_regressor"] @ v
    if model_type == "smpl":
        rest = J[:24]
    else:
        lm, rm = _MIDDLE1[model_type]
        if len(J) <= rm:
            raise InputError(f"a {model_type} model needs {rm + 1} regressed joints, the file has {len(J)}", path)
        rest = np.concatenate([J[:22], J[[lm, rm]]], axis=0)
    sole_y = float(v[:, 1].min())
    names = list(SMPL_JOINT_NAMES)
    ankle_h = float(np.mean([rest[names.index(n), 1] for n in ("left_ankle", "right_ankle")]) - sole_y)
    toe_h = float(np.mean([rest[names.index(n), 1] for n in ("left_foot", "right_foot")]) - sole_y)
    return Skeleton(
        rest_joints_m=rest,
        height_m=float(v[:, 1].max() - sole_y),
        ankle_height_m=max(ankle_h, 0.0),
        toe_height_m=max(toe_h, 0.0),
        source=f"smplx:{path}",
    )


def choose_skeleton(
    model_type: str, gender: str, betas: np.ndarray | None, body_model_dir, height_m: float | None
) -> Skeleton:
    """The subject's skeleton: the real body model when ``body_model_dir`` is given, else the bundled
    neutral one scaled to ``height_m`` (default: the neutral stature), with a one-line warning the first time."""
    if body_model_dir is not None:
        skel = skeleton_from_body_model(body_model_dir, model_type, gender, np.zeros(10) if betas is None else betas)
        if height_m is not None:  # an explicit height wins: scale the subject's own proportions
            s = float(height_m) / skel.height_m
            skel = Skeleton(
                skel.rest_joints_m * s,
                skel.height_m * s,
                skel.ankle_height_m * s,
                skel.toe_height_m * s,
                skel.source,
                scale=s,
            )
        return skel
    skel = neutral_skeleton(height_m)
    notice = (
        f"no --body-model-dir: using the neutral SMPL skeleton scaled to {skel.height_m:.2f} m "
        "(shape and gender ignored; --height-m sets the height)"
    )
    if notice not in _announced:
        _announced.add(notice)
        warn(notice)
    return skel
