from __future__ import annotations

from pathlib import Path
from typing import Optional  # [wm hook]

import typer


def main(
    labels_dir: Path = typer.Argument(..., help="A labels dataset directory (or one labels file)."),
    clip: str = typer.Option(..., "--clip", help="Clip id to track."),
    out: Path = typer.Option(..., "--out", help="Run directory: checkpoints, TensorBoard logs, exported actor."),
    num_envs: int = typer.Option(64, "--num-envs", min=1, help="Parallel environments."),
    iterations: int = typer.Option(500, "--iterations", min=1, help="PPO iterations (each: 24 steps per environment)."),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda (networks; physics always on the CPU)."),
    seed: int = typer.Option(0, "--seed", help="Random seed."),
    resume: bool = typer.Option(False, "--resume", help="Continue from the run directory's latest checkpoint."),
    save_interval: int = typer.Option(50, "--save-interval", min=1, help="Checkpoint every N iterations."),
    no_randomization: bool = typer.Option(False, "--no-randomization", help="Switch domain randomisation and pushes off."),
    wm: Optional[Path] = typer.Option(None, "--wm", help="WM checkpoint (wmtrain fit): gate torques with the WM from the start (the paper's 'WM w/o ft')."),  # [wm hook]
) -> None:
    """Train a G1 tracking policy for one clip with rsl_rl PPO (stage-1 imitation)."""
    from wmlabel.errors import InputError

    from wmtrain.env.config import EnvConfig, PushConfig, RandomizationConfig
    from wmtrain.ppo import PPOConfig, train

    if device not in ("cpu", "cuda") and not device.startswith("cuda:"):
        raise InputError(f"--device must be cpu or cuda, got '{device}'")
    env_cfg = EnvConfig()
    if no_randomization:
        env_cfg = EnvConfig(randomization=RandomizationConfig(enabled=False), pushes=PushConfig(enabled=False))
    res = train(labels_dir, clip, out, num_envs=num_envs, iterations=iterations, device=device, seed=seed, resume=resume,
                env_cfg=None if resume else env_cfg, ppo_cfg=None if resume else PPOConfig(save_interval=save_interval),
                wm_checkpoint=wm)  # [wm hook]
    i, f = res.initial, res.final
    typer.echo(f"trained {res.iterations} iterations → {res.run_dir}")
    typer.echo(f"mean return {i['mean_return']:.2f} → {f['mean_return']:.2f}; mean episode length {i['mean_length_steps']:.1f} → {f['mean_length_steps']:.1f} steps")
    for p in res.exported:
        typer.echo(f"exported {p}")
