from __future__ import annotations

from pathlib import Path

import typer


def parse_overrides(items: list[str]) -> dict:
    """``KEY=VALUE`` pairs, each VALUE read as a TOML value (bare words are strings)."""
    import tomllib

    from wmlabel.errors import InputError

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set expects KEY=VALUE, got '{item}'")
        try:
            out[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = value
    return out


def main(
    dataset_dir: Path = typer.Argument(..., help="Directory of labels Parquet files (wmlabel annotate output)."),
    out: Path = typer.Option(
        ..., "--out", help="Run directory: config, split, metrics, checkpoints. An existing run there is resumed."
    ),
    config: Path | None = typer.Option(
        None, "--config", help="TOML file of WMConfig fields (defaults: the paper's values)."
    ),
    epochs: int | None = typer.Option(
        None, "--epochs", help="Number of epochs, at least 1 (total, also when resuming)."
    ),
    device: str | None = typer.Option(None, "--device", help="cpu or cuda."),
    seed: int | None = typer.Option(None, "--seed", help="Seed of the split, augmentation and initialisation."),
    set_: list[str] = typer.Option([], "--set", help="Override a config field, KEY=VALUE (TOML value); repeatable."),
    restart: bool = typer.Option(
        False, "--restart", help="Ignore a run already in --out and start over (its files are overwritten)."
    ),
) -> None:
    """Train the LSTM weightlessness (WM) network on a labels dataset.

    Writes RUN_DIR/config.toml (resolved), split.json, metrics.jsonl (one line per epoch), last.pt, best.pt and
    plots/ of predicted vs target w for validation clips. Run it again with the same --out to resume after an
    interruption (or with a larger --epochs to train on).
    """
    import sys

    from wmlabel.errors import InputError
    from wmlabel.stages.output import check_out_path
    from wmtrain.wm.config import WMConfig
    from wmtrain.wm.fit import fit

    def say(message: str) -> None:
        # plain lines on stderr, one per epoch (also in log files); while the epoch bar is live, rich routes
        # sys.stderr above it
        print(message, file=sys.stderr, flush=True)

    if epochs is not None and epochs < 1:
        raise InputError(f"--epochs must be at least 1, got {epochs}")
    check_out_path(out)
    resuming = (out / "last.pt").is_file() and not restart
    if config is not None:
        cfg = WMConfig.from_toml(config)
    elif resuming and (out / "config.toml").is_file():
        cfg = WMConfig.from_toml(out / "config.toml")  # resume with the run's own config
    else:
        cfg = WMConfig()
    changes = parse_overrides(set_)
    for key, value in (("epochs", epochs), ("device", device), ("seed", seed)):
        if value is not None:
            changes[key] = value
    if changes:
        cfg = WMConfig.from_dict({**cfg.to_dict(), **changes})
    if cfg.epochs < 1:
        raise InputError(
            f"epochs must be at least 1, got {cfg.epochs} (0 epochs would train nothing and write no checkpoint)"
        )
    result = fit(
        dataset_dir,
        out,
        cfg,
        resume=not restart,
        log=say,
        show_progress=sys.stderr.isatty(),
    )
    b = result.best_metrics
    if b:
        say(
            f"best epoch {result.best_epoch}: {b.get('clips')} clips, interval IoU "
            f"{b.get('interval_iou', float('nan')):.3f}, "
            f"F1 {b.get('f1') if b.get('f1') is not None else float('nan'):.3f}"
            f", accuracy {b.get('accuracy', float('nan')):.3f} -> {out / 'best.pt'}"
        )
    if result.data_errors:
        say(f"{len(result.data_errors)} labels file(s) skipped (see {out / 'data_errors.json'})")
        raise typer.Exit(1)
