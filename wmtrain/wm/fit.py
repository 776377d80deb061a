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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import torch

from wmlabel.dataset import atomic_write_text
from wmlabel.errors import InputError
from wmtrain import data as wdata
from wmtrain import windows as ww
from wmtrain.wm import metrics as wmetrics
from wmtrain.wm.checkpoint import read_checkpoint, save_checkpoint
from wmtrain.wm.config import WMConfig
from wmtrain.wm.loss import total_loss
from wmtrain.wm.model import WMNet, build_model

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


# ------------------------------------------------------------------ data per epoch


@dataclass
class EpochData:
    """The training clips' inputs and augmented targets for one epoch."""

    inputs: list[np.ndarray]  # per clip (T, D) float32
    targets: list[np.ndarray]  # per clip (T, K) float32
    shifts: list[tuple[int, int]]  # per clip (start, end) interval shift in timesteps


def make_epoch_data(clips: list[wdata.ClipData], config: WMConfig, rng: np.random.Generator) -> EpochData:
    """Per clip: shift the interval by ±Δt (the joints' weightless set unchanged), draw δ, build x_t."""
    spec = config.window_spec()
    xs, ys, shifts = [], [], []
    for c in clips:
        s, e = ww.sample_interval_shift(config.interval_shift_frames, rng)
        y, _ = ww.shift_interval_targets(c.wm_target, c.weightless_interval, s, e)
        d = ww.sample_offsets(c.num_frames, config.max_future_offset_frames, rng, config.future_offset_per)
        xs.append(ww.build_inputs(c.q_rad, spec, d))
        ys.append(y)
        shifts.append((s, e))
    return EpochData(xs, ys, shifts)


def sequence_starts(lengths: list[int], sequence_frames: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` (clip, start) pairs: clips drawn in proportion to their length, starts uniform in
    [0, T − L] (0 for clips shorter than L, which are padded)."""
    lengths = np.asarray(lengths, dtype=np.float64)
    clip = rng.choice(len(lengths), size=count, p=lengths / lengths.sum())
    span = np.maximum(lengths[clip] - sequence_frames, 0).astype(np.int64)
    start = (rng.random(count) * (span + 1)).astype(np.int64)
    return np.stack([clip, start], axis=1)


def gather_batch(ep: EpochData, pairs: np.ndarray, L: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack sequences (clip, start) into (B, L, D) inputs, (B, L, K) targets, (B, L) mask."""
    B = len(pairs)
    D, K = ep.inputs[0].shape[1], ep.targets[0].shape[1]
    x = np.zeros((B, L, D), np.float32)
    y = np.ones((B, L, K), np.float32)
    m = np.zeros((B, L), bool)
    for b, (ci, s) in enumerate(pairs):
        xi, yi = ep.inputs[ci][s : s + L], ep.targets[ci][s : s + L]
        n = len(xi)
        x[b, :n], y[b, :n], m[b, :n] = xi, yi, True
        if n < L:  # pad by repeating the last step (masked out of the loss)
            x[b, n:] = xi[-1]
    return x, y, m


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


def evaluate(model: WMNet, clips: list[wdata.ClipData], config: WMConfig, joint_names: list[str], device="cpu") -> tuple[dict, dict[str, np.ndarray]]:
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


def _resolve_device(name: str) -> torch.device:
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise InputError(f"device '{name}' requested but CUDA is not available (torch {torch.__version__})")
    if name not in ("cpu",) and not name.startswith("cuda"):
        raise InputError(f"device must be 'cpu' or 'cuda[:N]', got '{name}'")
    return torch.device(name)


def _torch_seed(seed: int, epoch: int) -> int:
    return int(np.random.SeedSequence([seed, epoch, 7]).generate_state(1)[0])


def _check_resume_config(saved: WMConfig, wanted: WMConfig, run_dir: Path) -> WMConfig:
    a, b = saved.to_dict(), wanted.to_dict()
    diff = [k for k in a if a[k] != b[k] and k not in RESUMABLE_CHANGES]
    if diff:
        detail = ", ".join(f"{k}: {a[k]!r} -> {b[k]!r}" for k in diff)
        raise InputError(f"has a run with another config ({detail}); use a new --out directory or the same config", run_dir)
    return saved.replace(**{k: b[k] for k in RESUMABLE_CHANGES})


def fit(
    dataset_dir: str | Path,
    run_dir: str | Path,
    config: Optional[WMConfig] = None,
    *,
    resume: bool = True,
    log: Optional[Callable[[str], None]] = None,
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


def _fit(dataset_dir, run_dir: Path, config: WMConfig, resume: bool, say: Callable[[str], None], show_progress: bool) -> FitResult:
    device = _resolve_device(config.device)
    ds = wdata.load_dataset(dataset_dir, fps=config.timestep_hz)
    for e in ds.errors:
        say(f"skipped: {e}")
    by_id = {c.clip_id: c for c in ds.clips}

    last_path = run_dir / "last.pt"
    ckpt = read_checkpoint(last_path) if resume and last_path.is_file() else None
    if ckpt is not None:
        config = _check_resume_config(WMConfig.from_dict(ckpt["config"], last_path), config, run_dir)
        if ckpt["robot"] != ds.robot or list(ckpt["joint_names"]) != ds.joint_names:
            raise InputError(f"run was trained for robot '{ckpt['robot']}', the dataset is '{ds.robot}'", run_dir)
        train_ids, val_ids = list(ckpt["split"]["train"]), list(ckpt["split"]["val"])
        missing = [c for c in train_ids + val_ids if c not in by_id]
        if missing:
            raise InputError(f"run's clips {missing[:5]} are not in the dataset {dataset_dir}", run_dir)
        extra = sorted(set(by_id) - set(train_ids) - set(val_ids))
        if extra:
            say(f"{len(extra)} clip(s) added to the dataset since the run started are not used when resuming: {', '.join(extra[:5])}")
    elif config.val_clips:
        missing = [c for c in config.val_clips if c not in by_id]
        if missing:
            raise InputError(f"val_clips {missing} are not in the dataset (clips: {', '.join(sorted(by_id))})", dataset_dir)
        val_ids = sorted(set(config.val_clips))
        train_ids = sorted(c for c in by_id if c not in val_ids)
        if not train_ids:
            raise InputError("val_clips leaves no clip to train on", dataset_dir)
    else:
        groups = {cid: wdata.clip_group(c, config.stratify_by) for cid, c in by_id.items()} if config.stratify_by != "none" else None
        train_ids, val_ids = wdata.split_clips(list(by_id), config.val_fraction, config.seed, groups)
    train = [by_id[c] for c in train_ids]
    val = [by_id[c] for c in val_ids]
    eval_clips, eval_split = (val, "val") if val else (train, "train")

    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run_dir / "config.toml", config.to_toml())
    wdata.write_split(run_dir / "split.json", train_ids, val_ids, config.seed, config.val_fraction, ds.clips, {cid: wdata.clip_group(by_id[cid], config.stratify_by) for cid in train_ids + val_ids})
    if ds.errors:
        atomic_write_text(run_dir / "data_errors.json", json.dumps(ds.errors, indent=2) + "\n")

    torch.manual_seed(config.seed)
    K = len(ds.joint_names)
    model = build_model(config, K)
    if ckpt is None:
        mean, std = wdata.joint_statistics(train)
        model.set_normalisation(mean, std)
    model.to(device)
    opt_cls = torch.optim.AdamW if config.optimizer.lower() == "adamw" else torch.optim.Adam
    optimizer = opt_cls(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    start_epoch, best = 0, {"epoch": 0, "score": -math.inf, "metrics": {}}
    if ckpt is not None:
        model.load_state_dict(ckpt["model_state"])
        optimizer.load_state_dict(ckpt["optimizer_state"])
        start_epoch, best = int(ckpt["epoch"]), ckpt["best"]
        say(f"resuming {run_dir} after epoch {start_epoch}")
    _truncate_metrics(run_dir / "metrics.jsonl", start_epoch)

    writer = None
    if config.tensorboard:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(run_dir / "tb"))

    L = config.sequence_frames
    total_frames = sum(c.num_frames for c in train)
    n_seq = config.sequences_per_epoch or int(math.ceil(total_frames / L))
    say(f"{len(train)} training clips ({total_frames} timesteps at {config.timestep_hz:g} Hz), {len(val)} validation clips; {n_seq} sequences of {L} steps per epoch, {config.epochs} epochs, device {device}, {torch.get_num_threads()} CPU thread(s)")

    last_metrics: dict = {}
    progress = _progress(show_progress, config.epochs, start_epoch)
    if progress is not None:  # log lines go above the live bar, not through it
        say = lambda msg: progress.console.print(msg, highlight=False)  # noqa: E731
    try:
        for epoch in range(start_epoch + 1, config.epochs + 1):
            t0 = time.perf_counter()
            rng = np.random.default_rng([config.seed, epoch])
            torch.manual_seed(_torch_seed(config.seed, epoch))
            ep = make_epoch_data(train, config, rng)
            pairs = sequence_starts([len(x) for x in ep.inputs], L, n_seq, rng)
            model.train()
            sums, batches = {"loss": 0.0, "bce": 0.0, "smoothness": 0.0}, 0
            for b0 in range(0, n_seq, config.batch_sequences):
                x, y, m = gather_batch(ep, pairs[b0 : b0 + config.batch_sequences], L)
                x, y, m = (torch.from_numpy(a).to(device) for a in (x, y, m))
                logits, _ = model.forward_logits(x)
                loss, parts = total_loss(logits, y, m, config.smoothness_weight)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if config.grad_clip_norm > 0:
                    torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip_norm)
                optimizer.step()
                for k in sums:
                    sums[k] += parts[k]
                batches += 1
            train_time = time.perf_counter() - t0
            ev, _ = evaluate(model, eval_clips, config, ds.joint_names, device)
            score = _score(ev, config.select_best_by)
            is_best = score > best["score"]
            line = {
                "epoch": epoch,
                "train_loss": sums["loss"] / batches,
                "train_bce": sums["bce"] / batches,
                "train_smoothness": sums["smoothness"] / batches,
                "train_samples_per_s": n_seq * L / train_time,
                "eval_split": eval_split,
                **{f"val_{k}": v for k, v in ev.items()},
                "best": is_best,
                "time_s": time.perf_counter() - t0,
            }
            state = {
                "config": config.to_dict(),
                "model_state": model.state_dict(),
                "optimizer_state": optimizer.state_dict(),
                "epoch": epoch,
                "robot": ds.robot,
                "joint_names": ds.joint_names,
                "timestep_hz": config.timestep_hz,
                "split": {"train": train_ids, "val": val_ids},
                "version": _version(),
            }
            if is_best:
                best = {"epoch": epoch, "score": score, "metrics": _plain(ev)}
                save_checkpoint(run_dir / "best.pt", {**state, "best": best})
            # the checkpoint first, then the metrics line: a resume drops lines past the checkpoint
            save_checkpoint(last_path, {**state, "best": best})
            with open(run_dir / "metrics.jsonl", "a") as fh:
                fh.write(json.dumps(_plain(line)) + "\n")
            if writer is not None:
                for k, v in line.items():
                    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                        writer.add_scalar(k, v, epoch)
            say(
                f"epoch {epoch:3d}/{config.epochs}  loss {line['train_loss']:.4f}  {eval_split} loss {ev['loss']:.4f}  "
                f"IoU {ev['interval_iou']:.3f}  F1 {ev['f1']:.3f}  onset/offset {ev['onset_mae_frames']:.1f}/{ev['offset_mae_frames']:.1f} frames"
                f"  {line['train_samples_per_s']:.0f} samples/s{'  *best' if is_best else ''}"
            )
            last_metrics = line
            if progress is not None:
                progress.advance(0)
    finally:
        if progress is not None:
            progress.stop()
        if writer is not None:
            writer.close()

    if config.plot_clips > 0 and eval_clips and (run_dir / "best.pt").is_file():
        _plot_eval_clips(run_dir, eval_clips[: config.plot_clips], config, ds.joint_names)
    return FitResult(run_dir, max(start_epoch, config.epochs), int(best["epoch"]), best["metrics"], last_metrics, ds.errors, start_epoch)


def _plot_eval_clips(run_dir: Path, clips: list[wdata.ClipData], config: WMConfig, joint_names: list[str]) -> None:
    from wmtrain.wm.checkpoint import load_bundle
    from wmtrain.wm.plot import plot_levels

    bundle = load_bundle(run_dir / "best.pt")
    for c in clips:
        w = predict_clip_levels(bundle.model, c.q_rad, config.window_spec())
        t = np.arange(c.num_frames) / c.fps
        plot_levels(run_dir / "plots" / f"{c.clip_id}.png", t, w, c.wm_target, joint_names, title=f"{c.clip_id} (best epoch {bundle.epoch})")


def _truncate_metrics(path: Path, last_epoch: int) -> None:
    """Keep the metrics lines of epochs up to the checkpoint's (a crash may have left one more)."""
    if not path.is_file():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln)["epoch"] <= last_epoch]
    atomic_write_text(path, "".join(ln + "\n" for ln in keep))


def _plain(obj):
    """JSON-safe copy (NaN → None)."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _version() -> str:
    from wmtrain import __version__

    return __version__


def _progress(enabled: bool, total: int, done: int):
    if not enabled:
        return None
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from rich.console import Console

    p = Progress(TextColumn("epochs"), BarColumn(), TextColumn("{task.completed}/{task.total}"), TimeElapsedColumn(), TimeRemainingColumn(), transient=True, console=Console(stderr=True, soft_wrap=True))
    p.add_task("epochs", total=total, completed=done)
    p.start()
    return p


def read_metrics(run_dir: str | Path) -> list[dict]:
    """The per-epoch metrics of a run (metrics.jsonl)."""
    path = Path(run_dir) / "metrics.jsonl"
    return [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()] if path.is_file() else []
