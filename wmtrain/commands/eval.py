from __future__ import annotations

from pathlib import Path

import typer

KIND_LABELS = {"baseline": "baseline", "wm_no_ft": "WM w/o ft", "wm_ft": "WM+ft"}


def main(
    run_dir: Path = typer.Argument(..., help="A run directory (wmtrain ppo, wmtrain ppo --wm, or wmtrain finetune)."),
    task: str = typer.Option(..., "--task", help="sit, lie, lean-shoulder or lean-elbow."),
    trials: int = typer.Option(50, "--trials", min=1, help="Trials per condition (paper: 50)."),
    compare: list[Path] | None = typer.Option(
        None, "--compare", help="More run directories to evaluate alike (repeatable); rows are named by run kind."
    ),
    out: Path | None = typer.Option(None, "--out", help="Output directory (default: RUN_DIR/eval/TASK)."),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda (networks; physics always on the CPU)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the first trial batch (batch b uses seed + b)."),
    num_envs: int = typer.Option(50, "--num-envs", min=1, help="Trials simulated in parallel."),
    record: int = typer.Option(
        1, "--record", min=0, help="Rerun recordings of the first N trials of every condition and run."
    ),
    no_randomization: bool = typer.Option(
        False, "--no-randomization", help="Switch domain randomisation and pushes off (the paper keeps them on)."
    ),
    pushes: bool | None = typer.Option(
        None, "--pushes/--no-pushes", help="Random pushes during the trials. Default: as the paper, only for lean "
        "(on the free leg); sit and lie get the paper's randomisation table, which has no pushes."
    ),
    condition_source: str = typer.Option(
        "scene",
        "--conditions",
        help="'scene' (the one trained clip meets every condition: sit/lie the condition's chair/bed, lean its free "
        "leg raised to the condition's height), 'demo' (a generated demo clip per condition) or 'library' (a "
        "motion-library run's own clip per condition, where it trained on one).",
    ),
    sim2sim: bool = typer.Option(
        False, "--sim2sim", help="Run the trials on a model the policy was not trained on: the MJCF's capsule feet "
        "and MuJoCo's default solver settings (the paper validates its Isaac Gym policies in MuJoCo)."
    ),
) -> None:
    """Run the paper's evaluation protocol and write its two tables (tracking errors; success rates).

    Conditions: sit on chairs of 0.20 / 0.25 / 0.30 m, lie on beds at 0° / 45° / 90°, lean with the free
    leg raised 0.1 / 0.2 / 0.3 m and pushed; TRIALS seeded trials per condition, domain randomisation on.
    Writes OUT/tracking.{md,csv}, OUT/success.{md,csv}, OUT/tables.md, OUT/trials.parquet (one row per
    trial), OUT/eval.json and OUT/recordings/*.rrd. See docs/evaluation.md.
    """
    import time

    from wmlabel.stages.output import check_out_path
    from wmtrain.evaluate.protocol import SIM2SIM_PHYSICS, ProtocolConfig

    _check_options(task, device, condition_source)
    runs = [run_dir] + list(compare or [])
    names = _row_names(runs)
    out = check_out_path(out or run_dir / "eval" / task)
    out.mkdir(parents=True, exist_ok=True)
    cfg = ProtocolConfig(
        trials=trials,
        seed=seed,
        num_envs=min(num_envs, trials),
        randomization=not no_randomization,
        pushes=pushes,
        record_trials=record,
        condition_source=condition_source,
        physics=dict(SIM2SIM_PHYSICS) if sim2sim else None,
    )
    t0 = time.time()
    records = _evaluate(runs, names, task, cfg, out, device, record)
    wall = time.time() - t0
    _write_results(out, records, task, names, runs, cfg, seed, trials, no_randomization, wall, device)


def _check_options(task: str, device: str, condition_source: str) -> None:
    """One-line errors for a bad --task, --device or --conditions, before any work."""
    from wmlabel.errors import InputError
    from wmtrain.evaluate.success import TASKS

    if task not in TASKS:
        raise InputError(f"--task must be one of {', '.join(TASKS)}, got '{task}'")
    if device not in ("cpu", "cuda") and not device.startswith("cuda:"):
        raise InputError(f"--device must be cpu or cuda, got '{device}'")
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise InputError("CUDA is not available on this machine; use --device cpu", device)
    if condition_source not in ("scene", "demo", "library"):
        raise InputError(f"--conditions must be scene, demo or library, got '{condition_source}'")


def _row_names(runs: list[Path]) -> list[str]:
    """Table row names by run kind (fails early on a bad run directory); repeated kinds get the folder name."""
    from wmtrain.runs import read_run

    names = [KIND_LABELS.get(k, k) for k in (read_run(r)["kind"] for r in runs)]
    return [f"{n} ({runs[i].name})" if names.count(n) > 1 else n for i, n in enumerate(names)]


def _write_results(out, records, task, names, runs, cfg, seed, trials, no_randomization, wall, device) -> None:
    """The two tables (Markdown and CSV), the per-trial Parquet and eval.json; the tables are echoed."""
    import json

    from wmlabel.dataset import atomic_write_text
    from wmtrain.evaluate.records import write_records, write_tables

    md = write_tables(
        out,
        records,
        task,
        f"{trials} trials per condition, seed {seed}, domain randomisation "
        f"{'off' if no_randomization else 'on'}"
        f"{'; sim-to-sim: capsule feet, MuJoCo default solver' if cfg.physics else ''}; {wall:.0f} s wall.",
    )
    meta = {
        "task": task,
        "trials": trials,
        "runs": {n: str(r.resolve()) for n, r in zip(names, runs, strict=True)},
        "protocol": cfg.to_dict(),
        "wall_s": wall,
        "device": device,
    }
    write_records(records, out / "trials.parquet", meta)
    atomic_write_text(out / "eval.json", json.dumps(meta, indent=2, default=str))
    typer.echo(md)
    typer.echo(f"→ {out} ({len(records)} trials, {wall:.0f} s)")


def _evaluate(runs, names, task, cfg, out, device, record) -> list:
    """Every run through the protocol, with a progress bar on a terminal (demo clips generated once)."""
    from wmlabel.progress import progress_bar
    from wmtrain.evaluate.protocol import conditions, evaluate_run
    from wmtrain.runs import read_run

    conds = conditions(task)
    records = []
    lean_refs = None
    with progress_bar(len(runs) * len(conds) * cfg.trials, f"eval {task}") as advance:
        for r, name in zip(runs, names, strict=True):
            if lean_refs is None and cfg.condition_source == "demo":
                from wmlabel.robots import get_profile
                from wmtrain.env.config import EnvConfig
                from wmtrain.evaluate.protocol import demo_references

                ec = EnvConfig.from_dict(read_run(r)["env"])
                lean_refs = demo_references(task, out / "conditions", get_profile(ec.robot), ec.control_dt_s)
            records += evaluate_run(
                r,
                task,
                cfg,
                experiment=name,
                device=device,
                record_dir=out / "recordings" if record else None,
                progress=advance,
                lean_refs=lean_refs,
            )
    return records
