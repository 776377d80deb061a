from __future__ import annotations

from pathlib import Path

import typer


def main(
    out: Path = typer.Option(Path("wmlabel-demo"), "--out", help="Output root."),
    executor: str = typer.Option("local", "--executor", help="local (process pool) or ray."),
    workers: int | None = typer.Option(None, "--workers", help="Parallel workers."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write a labels plot PNG per clip to <out>/plots/."),
) -> None:
    """Run the built-in demo (sit, lie, lean → labelled G1 motion), print the summary and plot the labels.

    Same as `wmlabel run pipelines/demo.toml --out DIR`: synthetic human motions are generated into
    <out>/inputs/, retargeted to the G1 at 50 fps, smoothed and labelled; needs no network and no
    body-model files. Look at the result with `wmlabel view <out>/labels`.
    """
    from wmlabel.pipeline import load_pipeline, pipelines_dir, print_summary, run_pipeline

    cfg = load_pipeline(pipelines_dir() / "demo.toml", out=out)
    summary = run_pipeline(cfg, executor=executor, workers=workers)
    print_summary(summary)
    if plot:
        for path in write_plots(summary, out / "plots"):
            typer.echo(f"plot: {path}")
    if summary.failed:
        raise typer.Exit(1)


def write_plots(summary, plot_dir: Path) -> list[Path]:
    """One labels plot PNG per labelled clip (the viewer's ``plot_labels``)."""
    from wmlabel.motion import load_labels
    from wmlabel.viz.plot import plot_labels

    paths = []
    for c in summary.clips:
        lab = c.outputs.get("annotate")
        if c.status.get("annotate") in ("done", "skipped") and lab and Path(lab).is_file():
            png = plot_dir / f"{c.clip_id}.png"
            if png.is_file() and png.stat().st_mtime >= Path(lab).stat().st_mtime:
                paths.append(png)  # up to date, like the labels it shows
                continue
            paths.append(plot_labels(load_labels(lab), png))
    return paths
