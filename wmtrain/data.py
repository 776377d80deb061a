"""Training data for the WM network: ``labels`` clips on the 50 Hz timestep grid, the split, the statistics.

Labels files are read only through :func:`wmlabel.motion.load_labels` (which validates them against
``schemas/labels.json``). Other kinds of Parquet file in the directory are skipped silently; a labels
file that cannot be read is reported and skipped.

Timesteps: the paper controls at 50 Hz and counts Δt = 20 and the window in those timesteps, so a
clip at another rate is resampled to 50 fps here (joint angles linearly, labels by nearest frame);
frames of a 120 fps source are never counted as timesteps.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmlabel import dataset as wds
from wmlabel.errors import InputError, SchemaError
from wmlabel.retarget.resample import resample_times
from wmlabel.stages.batch import file_error_line

#: The control rate the paper's timesteps are counted at.
TIMESTEP_HZ = 50.0


@dataclass
class ClipData:
    """One clip on the timestep grid: inputs and targets for the WM network."""

    clip_id: str
    q_rad: np.ndarray  # (T, K) float32 joint positions, profile order, at ``fps``
    wm_target: np.ndarray  # (T, K) float32, 1 active, 0 weightless
    weightless_interval: np.ndarray  # (T,) bool, the exact interval I
    fps: float  # the grid's rate (TIMESTEP_HZ)
    source_fps: float  # the labels file's rate
    source_num_frames: int
    path: Path | None = None
    metadata: dict = field(default_factory=dict, repr=False)  # the labels file's metadata

    @property
    def num_frames(self) -> int:
        return len(self.q_rad)

    @property
    def num_joints(self) -> int:
        return self.q_rad.shape[1]


def resample_linear(x: np.ndarray, fps: float, times_s: np.ndarray) -> np.ndarray:
    """Per-column linear interpolation of (T, ...) samples at ``fps`` onto ``times_s``."""
    x = np.asarray(x, dtype=np.float64)
    src = np.arange(len(x)) / fps
    flat = x.reshape(len(x), -1)
    out = np.stack([np.interp(times_s, src, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return out.reshape((len(times_s),) + x.shape[1:])


def resample_nearest(x: np.ndarray, fps: float, times_s: np.ndarray) -> np.ndarray:
    """Nearest-frame resampling (for labels: booleans and 0/1 targets stay crisp)."""
    idx = np.clip(np.rint(np.asarray(times_s) * fps).astype(np.int64), 0, len(x) - 1)
    return np.asarray(x)[idx]


def clip_from_labels(labels, path: Path | None = None, fps: float = TIMESTEP_HZ) -> ClipData:
    """A :class:`wmlabel.motion.Labels` → :class:`ClipData` on the ``fps`` grid."""
    m = labels.motion
    q, target, interval = m.dof_pos_rad, labels.wm_target, labels.weightless_interval
    if abs(m.fps - fps) > 1e-6:
        times = resample_times(m.num_frames, m.fps, fps)
        q = resample_linear(q, m.fps, times)
        target = resample_nearest(target, m.fps, times)
        interval = resample_nearest(interval, m.fps, times)
    if not (np.isfinite(q).all() and np.isfinite(target).all()):
        raise InputError("dof_pos_rad or wm_target has non-finite values", path)
    md = labels.full_metadata()
    return ClipData(
        clip_id=m.clip_id,
        q_rad=np.asarray(q, dtype=np.float32),
        wm_target=np.clip(np.asarray(target, dtype=np.float32), 0.0, 1.0),
        weightless_interval=np.asarray(interval, dtype=bool),
        fps=fps,
        source_fps=m.fps,
        source_num_frames=m.num_frames,
        path=path,
        metadata=md,
    )


@dataclass
class LoadedDataset:
    clips: list[ClipData]
    errors: list[str]  # one line per file that was skipped
    robot: str
    joint_names: list[str]


def load_dataset(dataset_dir: str | Path, fps: float = TIMESTEP_HZ, min_frames: int = 2) -> LoadedDataset:
    """Every ``labels`` clip under ``dataset_dir`` (recursively), on the ``fps`` grid.

    All clips must share one robot and joint order (the first readable file's). Files of another
    schema kind are ignored; unreadable labels, a duplicate clip_id or another robot are reported in
    ``errors`` and skipped. Raises InputError when no clip is usable.
    """
    from wmlabel.motion import load_labels

    dataset_dir = Path(dataset_dir)
    if not dataset_dir.exists():
        raise InputError("no such dataset directory", dataset_dir)
    clips: list[ClipData] = []
    errors: list[str] = []
    robot, names = None, None
    seen: set[str] = set()
    for f in wds.iter_parquet_files([dataset_dir]):
        try:
            kind = wds.read_metadata(f).get("schema")
        except SchemaError as exc:
            errors.append(str(exc))
            continue
        if kind != "labels":
            continue
        try:
            clip = clip_from_labels(load_labels(f), f, fps)
        except Exception as exc:  # one bad file is reported and skipped; the rest still trains / predicts
            errors.append(file_error_line(exc, f))
            continue
        md = clip.metadata
        if robot is None:
            robot, names = md["robot"], list(md["joint_names"])
        if md["robot"] != robot or list(md["joint_names"]) != names:
            errors.append(
                f"{f}: robot '{md['robot']}' with {len(md['joint_names'])} joints differs from the dataset's "
                f"'{robot}' ({len(names)} joints)"
            )
            continue
        if clip.clip_id in seen:
            errors.append(f"{f}: duplicate clip_id '{clip.clip_id}'")
            continue
        if clip.num_frames < min_frames:
            errors.append(f"{f}: only {clip.num_frames} timesteps at {fps:g} Hz")
            continue
        seen.add(clip.clip_id)
        clips.append(clip)
    if not clips:
        detail = f" ({len(errors)} unreadable, the first: {errors[0]})" if errors else ""
        raise InputError(f"no usable labels clips{detail}", dataset_dir)
    return LoadedDataset(clips=clips, errors=errors, robot=robot, joint_names=names)


# ------------------------------------------------------------------ split


def split_clips(
    clip_ids: list[str], val_fraction: float, seed: int, groups: dict[str, str] | None = None
) -> tuple[list[str], list[str]]:
    """Seeded split by clip: (train ids, validation ids), each sorted.

    ``round(val_fraction · n)`` clips go to validation, at least one when ``val_fraction > 0`` and
    there are two or more clips; with a single clip everything trains and nothing validates.

    With ``groups`` (clip id → group, e.g. the scene: chair / bed / wall) the split is stratified:
    each group of two or more clips gives ``round(val_fraction · n)`` of them (at least one) to
    validation, so every kind of motion is both trained on and validated; a group of one clip
    trains. When that leaves no validation clip at all, the plain split is used.
    """
    if groups:
        by_group: dict[str, list[str]] = {}
        for cid in sorted(set(clip_ids)):
            by_group.setdefault(str(groups.get(cid)), []).append(cid)
        train, val = [], []
        for gi, g in enumerate(sorted(by_group)):
            members = by_group[g]
            if len(members) < 2:
                train += members
                continue
            t, v = split_clips(members, val_fraction, seed + 7919 * (gi + 1))
            train += t
            val += v
        if val or val_fraction <= 0:
            return sorted(train), sorted(val)
    ids = sorted(set(clip_ids))
    n = len(ids)
    n_val = int(round(val_fraction * n))
    if val_fraction > 0 and n >= 2:
        n_val = min(max(n_val, 1), n - 1)
    else:
        n_val = 0
    perm = np.random.default_rng(seed).permutation(n)
    val = sorted(ids[i] for i in perm[:n_val])
    train = sorted(ids[i] for i in perm[n_val:])
    return train, val


def clip_group(clip: ClipData, key: str) -> str:
    """The stratification group of a clip: ``"scene"`` → the labels' scene name (chair, bed, wall, …)."""
    if key == "scene":
        return str((clip.metadata.get("scene") or {}).get("name") or "none")
    return "all"


def write_split(
    path: Path,
    train: list[str],
    val: list[str],
    seed: int,
    val_fraction: float,
    clips: list[ClipData],
    groups: dict[str, str] | None = None,
) -> None:
    by_id = {c.clip_id: c for c in clips}
    doc = {
        "seed": seed,
        "val_fraction": val_fraction,
        "groups": groups or {},
        "train": train,
        "val": val,
        "files": {cid: str(by_id[cid].path) if by_id[cid].path else None for cid in train + val},
    }
    wds.atomic_write_text(path, json.dumps(doc, indent=2) + "\n")


# ------------------------------------------------------------------ normalisation


def joint_statistics(clips: list[ClipData], min_std_rad: float = 1e-2) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint mean and standard deviation (rad) of q over every frame of ``clips``.

    The std is floored at ``min_std_rad`` so that a joint that never moves in the training split
    (a locked wrist, a still arm) is not blown up into noise at test time."""
    q = np.concatenate([c.q_rad for c in clips]).astype(np.float64)
    return q.mean(axis=0).astype(np.float32), np.maximum(q.std(axis=0), min_std_rad).astype(np.float32)
