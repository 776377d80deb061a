"""Shape- and gender-aware rest skeletons from a real SMPL / SMPL-H / SMPL-X model file, via ``smplx``.

Only the rest joints are taken from the model (``J = J_regressor · (v_template + shapedirs · betas)``);
posing is done by :func:`wmlabel.ingest.skeleton.smpl_fk`, which follows smplx's joint chain exactly
(``tests/test_ingest_smplx.py`` checks the two agree). For SMPL-H / SMPL-X, SMPL's hand joints 22/23
are taken at the middle-finger base (``left/right_middle1``), the nearest equivalent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wmlabel.errors import InputError
from wmlabel.ingest.skeleton import SMPL_JOINT_NAMES, Skeleton

# index of left/right middle1 in each model's joint list (hand root of SMPL's joints 22, 23)
_MIDDLE1 = {"smplh": (25, 40), "smplx": (28, 43)}
_FILE_PREFIX = {"smpl": "SMPL", "smplh": "SMPLH", "smplx": "SMPLX"}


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


def skeleton_from_body_model(body_model_dir: str | Path, model_type: str, gender: str, betas: np.ndarray) -> Skeleton:
    """Rest skeleton of a subject with shape ``betas`` from a real body model (through smplx)."""
    import smplx
    import torch

    path = find_model_file(body_model_dir, model_type, gender)
    betas = np.asarray(betas, dtype=np.float64).reshape(-1)
    try:
        model = smplx.create(
            str(path),
            model_type=model_type,
            gender=gender if gender in ("male", "female", "neutral") else "neutral",
            num_betas=len(betas),
            use_pca=False,
            ext=path.suffix.lstrip("."),
        )
    except Exception as exc:  # smplx raises assorted errors for a bad or mismatched file
        raise InputError(f"cannot load {model_type} body model ({type(exc).__name__}: {exc})", path) from None
    with torch.no_grad():
        nb = int(model.shapedirs.shape[-1])
        b = torch.zeros(1, nb, dtype=model.shapedirs.dtype)
        b[0, : min(nb, len(betas))] = torch.as_tensor(betas[:nb], dtype=model.shapedirs.dtype)
        v = model.v_template[None] + torch.einsum("bl,mkl->bmk", b, model.shapedirs)
        J = torch.einsum("bik,ji->bjk", v, model.J_regressor)[0].numpy().astype(np.float64)
        v = v[0].numpy().astype(np.float64)
    if model_type == "smpl":
        rest = J[:24]
    else:
        lm, rm = _MIDDLE1[model_type]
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
