"""Training loop of the WM network: truncated sequences, augmentation, validation, checkpoints, resume.

A run directory holds::

    config.toml         the resolved config (every field, defaults included)
    split.json          the seeded train / validation split by clip (and the files used)
    metrics.jsonl       one JSON object per epoch (train loss parts, validation metrics)
    last.pt, best.pt    checkpoints (see wmtrain.wm.checkpoint); best by config.select_best_by
    data_errors.json    labels files that were skipped (only when there were some)
    plots/<clip>.png    predicted vs target w for validation clips (best model, at the end)
    tb/                 TensorBoard events (config.tensorboard)

Epoch e (1-based) draws its augmentation and sequence starts from ``default_rng([seed, e])`` and
seeds torch (dropout) with ``(seed, e)``, so a resumed run continues exactly as an uninterrupted
one would have, and two runs with the same seed and data are identical on the same machine.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from wmlabel import __version__
from wmlabel.dataset import atomic_write_text
from wmlabel.errors import InputError
from wmlabel.log import warn
from wmlabel.progress import progress_bar
from wmtrain import data as wdata
from wmtrain import windows as ww
from wmtrain.state_check import check_state_dict, require_fields
from wmtrain.wm import metrics as wmetrics
from wmtrain.wm.batches import gather_batch, make_epoch_data, sequence_starts
from wmtrain.wm.checkpoint import read_checkpoint, save_checkpoint
from wmtrain.wm.config import WMConfig, resolve_device
from wmtrain.wm.loss import total_loss
from wmtrain.wm.model import WMNet, build_model
from wmtrain.wm.runlog import plain as _plain
from wmtrain.wm.runlog import read_metrics, truncate_metrics

#: Config fields that may differ when resuming a run (they do not change what is learnt).
RESUMABLE_CHANGES = ("epochs", "device", "num_threads", "tensorboard", "plot_clips")


@dataclass
class FitResult:
    run_dir: Path
    epochs_done: int
    best_epoch: int
    best_metrics: dict
    last_metrics: dict
    data_errors: list[str] = field(default_factory=list)
    resumed_from_epoch: int = 0


# ------------------------------------------------------------------ evaluation


@torch.no_grad()
def predict_clip_levels(model: WMNet, q_rad: np.ndarray, spec: ww.WindowSpec, device="cpu") -> np.ndarray:
    """w (T, K) for one whole clip on the timestep grid: δ = 0, stateful from the first frame."""
    was_training = model.training
    model.eval()
    x = torch.from_numpy(ww.build_inputs(q_rad, spec)).unsqueeze(0).to(device)
    w, _ = model(x)
    model.train(was_training)
    return w[0].cpu().numpy().astype(np.float32)


def evaluate(
    model: WMNet, clips: list[wdata.ClipData], config: WMConfig, joint_names: list[str], device="cpu"
) -> tuple[dict, dict[str, np.ndarray]]:
    """Validation metrics over ``clips`` with exact labels (no shift, δ = 0) and the loss parts.

    Returns (aggregate metrics incl. ``loss``, per-clip predictions)."""
    spec = config.window_spec()
    per_clip, preds = {}, {}
    for c in clips:
        w = predict_clip_levels(model, c.q_rad, spec, device)
        preds[c.clip_id] = w
        per_clip[c.clip_id] = wmetrics.clip_metrics(w, c.wm_target)
    agg = wmetrics.aggregate(per_clip, joint_names)
    agg["loss"] = agg["bce"] + config.smoothness_weight * agg["smoothness"] if agg else math.nan
    agg["clip_iou"] = {cid: m["interval_iou"] for cid, m in per_clip.items()}
    return agg, preds


def _score(metrics: dict, select_by: str) -> float:
    """Higher is better."""
    if select_by == "interval_iou":
        # IoU first; the loss breaks ties (IoU is a step function of the weights)
        return metrics["interval_iou"] - 1e-6 * metrics["loss"]
    return -metrics["loss"]


# ------------------------------------------------------------------ the run


def _torch_seed(seed: int, epoch: int) -> int:
    return int(np.random.SeedSequence([seed, epoch, 7]).generate_state(1)[0])


def _check_resume_config(saved: WMConfig, wanted: WMConfig, run_dir: Path) -> WMConfig:
    a, b = saved.to_dict(), wanted.to_dict()
    diff = [k for k in a if a[k] != b[k] and k not in RESUMABLE_CHANGES]
    if diff:
        detail = ", ".join(f"{k}: {a[k]!r} -> {b[k]!r}" for k in diff)
        raise InputError(
            f"has a run with another config ({detail}); use a new --out directory or the same config", run_dir
        )
    return saved.replace(**{k: b[k] for k in RESUMABLE_CHANGES})


def fit(
    dataset_dir: str | Path,
    run_dir: str | Path,
    config: WMConfig | None = None,
    *,
    resume: bool = True,
    log: Callable[[str], None] | None = None,
    show_progress: bool = False,
) -> FitResult:
    """Train the WM network on the ``labels`` clips under ``dataset_dir``; outputs in ``run_dir``.

    When ``run_dir`` holds a ``last.pt`` (and ``resume``), training continues from it up to
    ``config.epochs`` (the config must match the saved one except for RESUMABLE_CHANGES).
    """
    config = config or WMConfig()
    threads = torch.get_num_threads()
    torch.set_num_threads(training_threads(config.num_threads))
    try:
        return _fit(dataset_dir, Path(run_dir), config, resume, log or (lambda _msg: None), show_progress)
    finally:
        torch.set_num_threads(threads)  # the caller's setting is restored


def training_threads(requested: int) -> int:
    """CPU threads for training: ``requested``, or for 0 a quarter of the cores (at least 1).

    The LSTM's small matrix products gain little from many threads, while an OpenMP team larger
    than the cores free on a shared machine stalls at every barrier: on a 2-core machine with one
    core busy, 2 threads trained ~18x slower than 1 (bench/fit.py)."""
    import os

    if requested > 0:
        return requested
    return max(1, min(torch.get_num_threads(), (os.cpu_count() or 1) // 4))


def _fit(
    dataset_dir, run_dir: Path, config: WMConfig, resume: bool, say: Callable[[str], None], show_progress: bool
) -> FitResult:
    device = resolve_device(config.device)
    ds = wdata.load_dataset(dataset_dir, fps=config.timestep_hz)
    for e in ds.errors:
        say(f"error: {e} (skipped)")
    by_id = {c.clip_id: c for c in ds.clips}
    last_path = run_dir / "last.pt"
    ckpt = read_checkpoint(last_path) if resume and last_path.is_file() else None
    if ckpt is not None:
        require_fields(ckpt, {"split": "dict", "optimizer_state": "dict", "best": "dict"}, last_path,
                       "WM checkpoint to resume")
        config = _check_resume_config(WMConfig.from_dict(ckpt["config"], last_path), config, run_dir)
    train_ids, val_ids = _split(ds, by_id, ckpt, config, dataset_dir, run_dir, say)
    train, val = [by_id[c] for c in train_ids], [by_id[c] for c in val_ids]
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run_dir / "config.toml", config.to_toml())
    groups = {cid: wdata.clip_group(by_id[cid], config.stratify_by) for cid in train_ids + val_ids}
    wdata.write_split(run_dir / "split.json", train_ids, val_ids, config.seed, config.val_fraction, ds.clips, groups)
    if ds.errors:
        atomic_write_text(run_dir / "data_errors.json", json.dumps(ds.errors, indent=2) + "\n")
    model, optimizer, start_epoch, best = _build(config, len(ds.joint_names), train, device, ckpt, last_path)
    if ckpt is not None:
        say(f"resuming {run_dir} after epoch {start_epoch}")
    truncate_metrics(run_dir / "metrics.jsonl", start_epoch)
    run = _Run(
        run_dir,
        config,
        model,
        optimizer,
        device,
        train,
        val or train,
        "val" if val else "train",
        ds.joint_names,
        {
            "robot": ds.robot,
            "joint_names": ds.joint_names,
            "timestep_hz": config.timestep_hz,
            "split": {"train": train_ids, "val": val_ids},
            "version": __version__,
        },
        best,
    )
    total_frames = sum(c.num_frames for c in train)
    say(
        f"{len(train)} training clips ({total_frames} timesteps at {config.timestep_hz:g} Hz), {len(val)} validation "
        f"clips; {run.sequences} sequences of {config.sequence_frames} steps per epoch, {config.epochs} epochs, "
        f"device {device}, {torch.get_num_threads()} CPU thread(s)"
    )
    last_metrics = _epochs(run, start_epoch, say, show_progress)
    if config.plot_clips > 0 and run.eval_clips and (run_dir / "best.pt").is_file():
        _plot_eval_clips(run_dir, run.eval_clips[: config.plot_clips], config, ds.joint_names)
    return FitResult(
        run_dir,
        max(start_epoch, config.epochs),
        int(run.best["epoch"]),
        run.best["metrics"],
        last_metrics,
        ds.errors,
        start_epoch,
    )


def _split(ds, by_id: dict, ckpt: dict | None, config: WMConfig, dataset_dir, run_dir: Path, say) -> tuple[list, list]:
    """(train ids, validation ids): the resumed run's own, the named ``val_clips``, or a seeded split."""
    if ckpt is not None:
        if ckpt["robot"] != ds.robot or list(ckpt["joint_names"]) != ds.joint_names:
            raise InputError(f"run was trained for robot '{ckpt['robot']}', the dataset is '{ds.robot}'", run_dir)
        train_ids, val_ids = list(ckpt["split"]["train"]), list(ckpt["split"]["val"])
        missing = [c for c in train_ids + val_ids if c not in by_id]
        if missing:
            raise InputError(f"run's clips {missing[:5]} are not in the dataset {dataset_dir}", run_dir)
        extra = sorted(set(by_id) - set(train_ids) - set(val_ids))
        if extra:
            warn(
                f"{len(extra)} clip(s) added to the dataset since the run started are not used when resuming: "
                f"{', '.join(extra[:5])}"
            )
        return train_ids, val_ids
    if config.val_clips:
        missing = [c for c in config.val_clips if c not in by_id]
        if missing:
            raise InputError(
                f"val_clips {missing} are not in the dataset (clips: {', '.join(sorted(by_id))})", dataset_dir
            )
        val_ids = sorted(set(config.val_clips))
        train_ids = sorted(c for c in by_id if c not in val_ids)
        if not train_ids:
            raise InputError("val_clips leaves no clip to train on", dataset_dir)
        return train_ids, val_ids
    groups = None
    if config.stratify_by != "none":
        groups = {cid: wdata.clip_group(c, config.stratify_by) for cid, c in by_id.items()}
    return wdata.split_clips(list(by_id), config.val_fraction, config.seed, groups)


def _build(config: WMConfig, num_joints: int, train: list, device, ckpt: dict | None, path: Path | None = None):
    """(model, optimiser, epochs done, best so far): fresh (normalised on the training clips) or from ``ckpt``."""
    torch.manual_seed(config.seed)
    model = build_model(config, num_joints)
    if ckpt is None:
        model.set_normalisation(*wdata.joint_statistics(train))
    model.to(device)
    opt_cls = torch.optim.AdamW if config.optimizer.lower() == "adamw" else torch.optim.Adam
    optimizer = opt_cls(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    if ckpt is None:
        return model, optimizer, 0, {"epoch": 0, "score": -math.inf, "metrics": {}}
    check_state_dict(
        model, ckpt["model_state"], path, what="model_state", context="the network of this run's config.toml"
    )
    model.load_state_dict(ckpt["model_state"])
    try:
        optimizer.load_state_dict(ckpt["optimizer_state"])
    except (ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise InputError(f"optimizer_state does not fit the network ({type(exc).__name__}: {exc})", path) from None
    return model, optimizer, int(ckpt["epoch"]), ckpt["best"]


@dataclass
class _Run:
    """What the epoch loop works on."""

    run_dir: Path
    config: WMConfig
    model: WMNet
    optimizer: torch.optim.Optimizer
    device: torch.device
    train: list
    eval_clips: list
    eval_split: str  # "val", or "train" when no clip is held out
    joint_names: list
    fixed: dict  # the checkpoint entries that do not change per epoch
    best: dict

    @property
    def sequences(self) -> int:
        total = sum(c.num_frames for c in self.train)
        return self.config.sequences_per_epoch or int(math.ceil(total / self.config.sequence_frames))


def _epochs(run: _Run, start_epoch: int, say, show_progress: bool) -> dict:
    """Epochs ``start_epoch + 1 .. config.epochs``: train, validate, checkpoint, log; returns the last line.

    The bar (:func:`wmlabel.progress.progress_bar`, stderr, only on a terminal) counts the epochs left; lines
    ``say`` writes to stderr while it is live are drawn above it."""
    config = run.config
    writer = None
    if config.tensorboard:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(run.run_dir / "tb"))
    last_metrics: dict = {}
    label = "epochs" if start_epoch == 0 else f"epochs {start_epoch + 1}..{config.epochs}"
    try:
        with progress_bar(max(config.epochs - start_epoch, 0), label, show=show_progress) as advance:
            for epoch in range(start_epoch + 1, config.epochs + 1):
                last_metrics = _one_epoch(run, epoch, writer, say)
                advance()
    finally:
        if writer is not None:
            writer.close()
    return last_metrics


def _train_epoch(run: _Run, epoch: int) -> dict:
    """One pass of ``run.sequences`` truncated sequences: mean loss parts and throughput."""
    config, L, n_seq = run.config, run.config.sequence_frames, run.sequences
    t0 = time.perf_counter()
    rng = np.random.default_rng([config.seed, epoch])
    torch.manual_seed(_torch_seed(config.seed, epoch))
    ep = make_epoch_data(run.train, config, rng)
    pairs = sequence_starts([len(x) for x in ep.inputs], L, n_seq, rng)
    run.model.train()
    sums, batches = {"loss": 0.0, "bce": 0.0, "smoothness": 0.0}, 0
    for b0 in range(0, n_seq, config.batch_sequences):
        x, y, m = gather_batch(ep, pairs[b0 : b0 + config.batch_sequences], L)
        x, y, m = (torch.from_numpy(a).to(run.device) for a in (x, y, m))
        logits, _ = run.model.forward_logits(x)
        loss, parts = total_loss(logits, y, m, config.smoothness_weight)
        run.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if config.grad_clip_norm > 0:
            torch.nn.utils.clip_grad_norm_(run.model.parameters(), config.grad_clip_norm)
        run.optimizer.step()
        for k in sums:
            sums[k] += parts[k]
        batches += 1
    out = {f"train_{k}": v / batches for k, v in sums.items()}
    out["train_samples_per_s"] = n_seq * L / (time.perf_counter() - t0)
    return out


def _one_epoch(run: _Run, epoch: int, writer, say) -> dict:
    """Train one epoch, validate, write best.pt / last.pt, then the metrics line; returns the line."""
    t0 = time.perf_counter()
    config = run.config
    trained = _train_epoch(run, epoch)
    ev, _ = evaluate(run.model, run.eval_clips, config, run.joint_names, run.device)
    score = float(_score(ev, config.select_best_by))
    is_best = score > run.best["score"]
    line = {
        "epoch": epoch,
        **trained,
        "eval_split": run.eval_split,
        **{f"val_{k}": v for k, v in ev.items()},
        "best": is_best,
        "time_s": time.perf_counter() - t0,
    }
    state = {
        "config": config.to_dict(),
        "model_state": run.model.state_dict(),
        "optimizer_state": run.optimizer.state_dict(),
        "epoch": epoch,
        **run.fixed,
    }
    if is_best:
        run.best = {"epoch": epoch, "score": score, "metrics": _plain(ev)}
        save_checkpoint(run.run_dir / "best.pt", {**state, "best": run.best})
    # the checkpoint first, then the metrics line: a resume drops lines past the checkpoint
    save_checkpoint(run.run_dir / "last.pt", {**state, "best": run.best})
    with open(run.run_dir / "metrics.jsonl", "a") as fh:
        fh.write(json.dumps(_plain(line)) + "\n")
    if writer is not None:
        for k, v in line.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                writer.add_scalar(k, v, epoch)
    say(
        f"epoch {epoch:3d}/{config.epochs}  loss {line['train_loss']:.4f}  {run.eval_split} loss {ev['loss']:.4f}  "
        f"IoU {ev['interval_iou']:.3f}  F1 {ev['f1']:.3f}  onset/offset {ev['onset_mae_frames']:.1f}/"
        f"{ev['offset_mae_frames']:.1f} frames  {line['train_samples_per_s']:.0f} samples/s"
        f"{'  *best' if is_best else ''}"
    )
    return line


def _plot_eval_clips(run_dir: Path, clips: list[wdata.ClipData], config: WMConfig, joint_names: list[str]) -> None:
    from wmtrain.wm.checkpoint import load_bundle
    from wmtrain.wm.plot import plot_levels

    bundle = load_bundle(run_dir / "best.pt")
    for c in clips:
        w = predict_clip_levels(bundle.model, c.q_rad, config.window_spec())
        t = np.arange(c.num_frames) / c.fps
        plot_levels(
            run_dir / "plots" / f"{c.clip_id}.png",
            t,
            w,
            c.wm_target,
            joint_names,
            title=f"{c.clip_id} (best epoch {bundle.epoch})",
        )


__all__ = ["FitResult", "evaluate", "fit", "predict_clip_levels", "read_metrics", "training_threads"]
