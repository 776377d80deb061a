from __future__ import annotations

from pathlib import Path

import typer


def main(
    run_dir: Path = typer.Argument(..., help="A run directory (wmtrain ppo, wmtrain ppo --wm, wmtrain finetune)."),
    save: Path = typer.Option(..., "--save", help="Rerun recording to write (.rrd)."),
    steps: int | None = typer.Option(
        None, "--steps", min=1, help="Control steps to roll out (default: to the clip's end)."
    ),
    labels_dir: Path | None = typer.Option(None, "--labels", help="Labels directory, if it moved since training."),
    randomize: bool = typer.Option(
        False, "--randomize", help="Keep domain randomisation and pushes on (off by default)."
    ),
    seed: int = typer.Option(0, "--seed", help="Random seed of the environment."),
) -> None:
    """Roll a trained policy out from the clip's start and record robot, reference and scene for rerun.

    With a WM run (WM w/o ft, WM+ft) every joint's geoms are coloured by its gate value w_t (blue active, red
    weightless) and the w_t of each joint is logged beside the reference's weightless labels (``labels/``), and the
    robot's contacts (green points, ``contacts/robot``) beside the contacts the labels mark on the reference."""
    from wmlabel.errors import InputError
    from wmlabel.motion import load_labels
    from wmlabel.stages.output import check_out_path
    from wmtrain.env.config import evaluation_overrides
    from wmtrain.env.reference import find_labels_file
    from wmtrain.evaluate.protocol import run_trials
    from wmtrain.evaluate.record import record_rerun
    from wmtrain.runs import load_run_policy, read_run

    if save.suffix != ".rrd":
        raise InputError("--save must name a .rrd file", save)
    check_out_path(save, file=True)
    overrides = {**evaluation_overrides(), "stepping": "loop"}
    if not randomize:
        overrides.update(randomization={"enabled": False}, pushes={"enabled": False})
    saved = read_run(run_dir)
    policy, env = load_run_policy(run_dir, num_envs=1, seed=seed, labels_dir=labels_dir, env_overrides=overrides)
    ros, traces = run_trials(policy, env, "", record=1, max_steps=steps)
    tr = traces[0]
    tr.labels = load_labels(find_labels_file(labels_dir or saved["labels"], env.reference.clip_id))
    record_rerun(env, tr, save)
    env.close()
    status = "fell" if ros[0].fell else "no fall"
    gate = "" if tr.gate_w is None else f", mean gate w {float(tr.gate_w.mean()):.2f}"
    typer.echo(f"{len(tr.rewards)} steps, return {tr.rewards.sum():.2f}, {status}{gate} → {save}")
