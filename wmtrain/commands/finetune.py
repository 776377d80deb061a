from __future__ import annotations

from pathlib import Path

import typer


def main(
    stage1_run: Path = typer.Argument(..., help="A stage-1 run directory written by `wmtrain ppo` (without --wm)."),
    wm: Path = typer.Option(..., "--wm", help="WM checkpoint written by `wmtrain fit` (best.pt or last.pt)."),
    out: Path = typer.Option(..., "--out", help="Run directory of the fine-tuned policy (must not hold checkpoints)."),
    iterations: int = typer.Option(
        2000, "--iterations", min=1, help="PPO iterations with the WM (paper: 2000 after 5000 of imitation)."
    ),
    num_envs: int | None = typer.Option(
        None, "--num-envs", min=1, help="Parallel environments (default: the stage-1 run's)."
    ),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda (networks; physics always on the CPU)."),
    seed: int | None = typer.Option(None, "--seed", help="Random seed (default: the stage-1 run's)."),
    labels_dir: Path | None = typer.Option(None, "--labels", help="Labels directory, if it moved since stage 1."),
    terminations: str = typer.Option(
        "robot", "--terminations", help="robot (episodes end when the robot falls, the evaluation's rule) or "
        "tracking (stage 1's tracking-error thresholds)."
    ),
) -> None:
    """Fine-tune a stage-1 policy with the WM network gating its torques (stage 2).

    The WM runs inside the environment each control step on the robot's own joint-position history, its
    current joint positions and the reference's next frames; its output w multiplies the PD torques
    (after the effort clip) and joins the actor's observation. The stage-1 weights are loaded into the
    wider network with zero weights on the new inputs, so training starts from the stage-1 behaviour.
    """
    from wmlabel.errors import InputError
    from wmlabel.stages.output import check_out_path
    from wmtrain.finetune import finetune

    if device not in ("cpu", "cuda") and not device.startswith("cuda:"):
        raise InputError(f"--device must be cpu or cuda, got '{device}'")
    if terminations not in ("robot", "tracking"):
        raise InputError(f"--terminations must be robot or tracking, got '{terminations}'")
    check_out_path(out)
    res = finetune(
        stage1_run, wm, out, iterations=iterations, num_envs=num_envs, device=device, seed=seed, labels_dir=labels_dir,
        terminations=terminations,
    )
    i, f = res.initial, res.final
    typer.echo(f"fine-tuned {res.iterations} iterations after {res.stage1_iterations} of stage 1 → {res.run_dir}")
    typer.echo(
        f"with WM: mean return {i['mean_return']:.2f} → {f['mean_return']:.2f}; mean episode length "
        f"{i['mean_length_steps']:.1f} → {f['mean_length_steps']:.1f} steps"
    )
    for p in res.exported:
        typer.echo(f"exported {p}")
