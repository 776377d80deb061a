from __future__ import annotations

from pathlib import Path

import typer


def main(
    run_dir: Path = typer.Argument(..., help="A run directory written by `wmtrain ppo`."),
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
    """Roll a trained policy out from the clip's start and record robot, reference and scene for rerun."""
    from wmlabel.errors import InputError
    from wmlabel.stages.output import check_out_path
    from wmtrain.evaluate.record import record_rerun
    from wmtrain.ppo import load_policy, rollout_policy

    if save.suffix != ".rrd":
        raise InputError("--save must name a .rrd file", save)
    check_out_path(save, file=True)
    from wmtrain.env.config import evaluation_overrides

    overrides = {**evaluation_overrides(), "stepping": "loop"}
    if not randomize:
        overrides.update(randomization={"enabled": False}, pushes={"enabled": False})
    policy, env = load_policy(run_dir, num_envs=1, labels_dir=labels_dir, env_overrides=overrides)
    ro = rollout_policy(policy, env, steps)
    record_rerun(env, ro, save)
    status = f"fell at step {ro.fell_at}" if ro.fell_at is not None else "tracked to the end"
    typer.echo(f"{len(ro.rewards)} steps, return {ro.rewards.sum():.2f}, {status} → {save}")
