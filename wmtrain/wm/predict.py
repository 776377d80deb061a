"""Predicted relaxation levels for labels clips, written as ``wm_prediction`` Parquet files.

The network runs on the 50 Hz timestep grid (clips at other rates are resampled, as in training);
its output is interpolated back onto the labels file's own frames, so a prediction file has exactly
the rows (``frame``, ``time_s``) of the labels file it was made from and can be overlaid on
``wm_target``. Files are named ``<clip_id>.wm_pred.parquet`` and go to their own folder: never into the
labels folder (or below it), which must stay readable as one ``labels`` table by pyarrow, DuckDB or Polars.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pyarrow as pa

from wmlabel import dataset as wds
from wmlabel.errors import InputError, SchemaError
from wmtrain import data as wdata
from wmtrain.wm.checkpoint import WMBundle, load_bundle
from wmtrain.wm.fit import predict_clip_levels

SUFFIX = ".wm_pred.parquet"


def prediction_path(out_dir: str | Path, clip_id: str) -> Path:
    safe = re.sub(r"[^A-Za-z0-9_.\-]+", "_", clip_id)
    return Path(out_dir) / f"{safe}{SUFFIX}"


def predict_clip(bundle: WMBundle, clip: wdata.ClipData, device: str = "cpu") -> np.ndarray:
    """w (source frames, K) for one clip: predicted on the timestep grid, back on the labels' frames."""
    w = predict_clip_levels(bundle.model, clip.q_rad, bundle.window_spec, device)
    if abs(clip.source_fps - clip.fps) < 1e-6 and len(w) == clip.source_num_frames:
        return w
    grid_t = np.arange(len(w)) / clip.fps
    src_t = np.arange(clip.source_num_frames) / clip.source_fps
    return np.stack([np.interp(src_t, grid_t, w[:, j]) for j in range(w.shape[1])], axis=1).astype(np.float32)


def prediction_table(w: np.ndarray, labels_metadata: dict, bundle: WMBundle) -> pa.Table:
    """A ``wm_prediction`` table for one clip; metadata derived from the labels file's."""
    from wmlabel.motion import fixed_list_array

    ckpt = bundle.path
    params = {"checkpoint": str(ckpt) if ckpt else None, "epoch": bundle.epoch, "timestep_hz": bundle.timestep_hz}
    extra = {
        "checkpoint_sha256": wds.file_sha256(ckpt) if ckpt and ckpt.is_file() else None,
        "config": bundle.config.to_dict(),
        **params,
    }
    md = wds.derive_metadata(labels_metadata, "wm_prediction", "wm_predict", params, wm_prediction=extra)
    T = len(w)
    fps = float(md["fps"])
    cols = {
        "clip_id": pa.array([md["clip_id"]] * T, pa.string()),
        "frame": pa.array(np.arange(T, dtype=np.int32)),
        "time_s": pa.array(np.arange(T) / fps),
        "wm_pred": fixed_list_array(np.asarray(w, dtype=np.float32)),
    }
    schema = wds.load_schema("wm_prediction").arrow_schema(wds.dims_from_metadata(md), md)
    return pa.Table.from_arrays([cols[f.name] for f in schema], schema=schema)


def load_prediction(path: str | Path) -> tuple[np.ndarray, dict]:
    """(w (T, K) float32, metadata) of a ``wm_prediction`` file."""
    from wmlabel.motion import fixed_list_to_numpy

    table, md = wds.read_table(path, "wm_prediction")
    return fixed_list_to_numpy(table.column("wm_pred"), (len(md["joint_names"]),), np.float32), md


def check_out_dir(dataset_dir: str | Path, out_dir: str | Path) -> None:
    """Refuse an ``out_dir`` that is the labels folder or inside it (prediction rows would mix with the labels)."""
    root = Path(dataset_dir).resolve()
    if root.is_file():
        root = root.parent
    out = Path(out_dir).resolve()
    if out == root or root in out.parents:
        raise InputError(
            f"--out must not be the labels folder {dataset_dir} or inside it (predictions would join "
            "the labels table); choose a folder of its own, e.g. runs/wm_pred",
            out_dir,
        )


def predict_dataset(
    checkpoint: str | Path | WMBundle, dataset_dir: str | Path, out_dir: str | Path, device: str = "cpu", log=None
) -> tuple[list[Path], list[str]]:
    """Predict every labels clip of ``dataset_dir`` into ``out_dir`` (a folder of its own, see
    :func:`check_out_dir`); returns (written files, errors)."""
    check_out_dir(dataset_dir, out_dir)
    bundle = checkpoint if isinstance(checkpoint, WMBundle) else load_bundle(checkpoint, device)
    ds = wdata.load_dataset(dataset_dir, fps=bundle.timestep_hz)
    say = log or (lambda _m: None)
    errors = list(ds.errors)
    written = []
    if ds.robot != bundle.robot or ds.joint_names != bundle.joint_names:
        raise InputError(
            f"dataset is for robot '{ds.robot}' ({len(ds.joint_names)} joints), the checkpoint for "
            f"'{bundle.robot}' ({bundle.num_joints})",
            dataset_dir,
        )
    for clip in ds.clips:
        try:
            w = predict_clip(bundle, clip, device)
            out = prediction_path(out_dir, clip.clip_id)
            wds.write_table(prediction_table(w, clip.metadata, bundle), out, "wm_prediction")
        except (SchemaError, InputError) as exc:
            errors.append(str(exc))
            continue
        written.append(out)
        say(f"{clip.clip_id}: {out}")
    return written, errors
