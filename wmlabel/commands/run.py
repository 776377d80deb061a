from __future__ import annotations

from pathlib import Path

import typer


def main(
    pipeline: Path = typer.Argument(..., help="Pipeline TOML (see pipelines/amass-template.toml)."),
    out: Path | None = typer.Option(None, "--out", help="Output root (overrides the file's 'output')."),
    executor: str = typer.Option("local", "--executor", help="local (process pool) or ray."),
    workers: int | None = typer.Option(
        None, "--workers", help="Parallel workers (default: CPU cores, at most one per input)."
    ),
    address: str | None = typer.Option(
        None,
        "--address",
        help="Ray cluster to join (e.g. 'auto' or 'ray://head:10001'); default: a local Ray instance.",
    ),
) -> None:
    """Run a pipeline (ingest/retarget → smooth → annotate) over every clip; skip what is up to date.

    Each stage's output is a dataset directory under the output root (retarget/, smooth/, labels/).
    Failures are listed in <out>/_errors.jsonl and the run goes on; the exit code is 1 when any clip
    failed. Rerunning skips clips whose input content and stage parameters are unchanged.
    """
    from wmlabel.pipeline import load_pipeline, print_summary, run_pipeline

    cfg = load_pipeline(pipeline, out=out)
    summary = run_pipeline(cfg, executor=executor, workers=workers, address=address)
    print_summary(summary)
    if summary.failed:
        raise typer.Exit(1)
