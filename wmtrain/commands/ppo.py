from __future__ import annotations

from pathlib import Path

import typer

from wmtrain.env.config import AIDS_ASSIST


def main(
    labels_dir: Path = typer.Argument(..., help="A labels dataset directory (or one labels file)."),
    clip: list[str] = typer.Option(..., "--clip", help="Clip id to track; repeat it for a motion library (each "
                                   "environment draws a clip)."),
    out: Path = typer.Option(..., "--out", help="Run directory: checkpoints, TensorBoard logs, exported actor."),
    num_envs: int = typer.Option(256, "--num-envs", min=1, help="Parallel environments."),
    iterations: int = typer.Option(400, "--iterations", min=1, help="PPO iterations (each: 24 steps per environment)."),
    device: str = typer.Option("cpu", "--device",
                               help="cpu or cuda: the networks, and with --backend warp the physics too."),
    seed: int = typer.Option(0, "--seed", help="Random seed."),
    resume: bool = typer.Option(False, "--resume", help="Continue from the run directory's latest checkpoint."),
    save_interval: int = typer.Option(50, "--save-interval", min=1, help="Checkpoint every N iterations."),
    no_randomization: bool = typer.Option(False, "--no-randomization",
                                          help="Switch domain randomisation and pushes off."),
    pushes: bool = typer.Option(False, "--pushes/--no-pushes", help="Random pushes on the pelvis during training "
                                "(on top of the paper's randomisation table, which has none; off by default)."),
    gains: str = typer.Option("asap", "--gains", help="PD gain set: asap (ASAP/PBHC stiff gains, 0.25 rad action "
                              "scale) or beyondmimic (10 Hz gains, effort-scaled actions); see docs/env.md."),
    aids: bool = typer.Option(True, "--aids/--no-aids", help="Learning aids over the run (on by default): "
                              f"{'root assistance fading to zero, ' if AIDS_ASSIST else ''}push/randomisation and "
                              "termination curricula, adaptive start sampling with half of "
                              "the episodes from the first frame (docs/env.md)."),
    residual: bool = typer.Option(True, "--residual/--no-residual", help="Actions as offsets from the reference pose "
                                  "(on by default, a documented deviation: the actor's zero output tracks the "
                                  "reference; --no-residual is the paper's q* = q_default + 0.25 a)."),
    ankle_feedback: float = typer.Option(2.5, "--ankle-feedback", min=0.0, help="Ankle balance feedback (a "
                                         "documented deviation, on by default): both ankle-pitch targets += GAIN · "
                                         "forward tilt error (pelvis gravity direction, robot − reference), through "
                                         "the action delay; 0 = off. docs/env.md \"Ankle feedback\"."),
    wm: Path | None = typer.Option(None, "--wm", help="WM checkpoint (wmtrain fit): gate torques with the WM from "
                                      "the start (the paper's 'WM w/o ft')."),
    backend: str | None = typer.Option(None, "--backend", help="Physics: cpu (C MuJoCo, default) or warp (MuJoCo "
                                          "Warp, all environments batched on --device); --resume keeps the run's."),
    nproc: int = typer.Option(1, "--nproc", min=1, help="Processes (GPUs) for distributed PPO via torchrun, each "
                              "with its own --num-envs environments."),
) -> None:
    """Train a G1 tracking policy for one clip, or a motion library of several, with rsl_rl PPO (stage-1
    imitation)."""
    import dataclasses

    from wmlabel.errors import InputError
    from wmlabel.stages.output import check_out_path
    from wmtrain.env.config import GAIN_SETS, EnvConfig, PushConfig, RandomizationConfig
    from wmtrain.ppo import PPOConfig, train

    if device not in ("cpu", "cuda") and not device.startswith("cuda:"):
        raise InputError(f"--device must be cpu or cuda, got '{device}'")
    if gains not in GAIN_SETS:
        raise InputError(f"--gains must be one of {', '.join(GAIN_SETS)}, got '{gains}'")
    env_cfg = EnvConfig(gains=gains, residual_actions=residual, ankle_tilt_feedback=ankle_feedback)
    if no_randomization:
        env_cfg = dataclasses.replace(env_cfg, randomization=RandomizationConfig(enabled=False),
                                      pushes=PushConfig(enabled=False))
    if not pushes:
        env_cfg = dataclasses.replace(env_cfg, pushes=PushConfig(enabled=False))
    if aids:
        env_cfg = env_cfg.with_training_aids(iterations * PPOConfig().num_steps_per_env)
    check_out_path(out)
    clip = clip[0] if len(clip) == 1 else list(clip)
    if backend is not None and backend not in ("cpu", "warp"):
        raise InputError(f"--backend must be cpu or warp, got '{backend}'")
    if nproc > 1:
        _launch_distributed(nproc, labels_dir, clip, out, num_envs, iterations, device, seed, resume, save_interval,
                            env_cfg, wm, backend)
        return
    res = train(labels_dir, clip, out, num_envs=num_envs, iterations=iterations, device=device, seed=seed,
                resume=resume,
                env_cfg=None if resume else env_cfg, ppo_cfg=None if resume else PPOConfig(save_interval=save_interval),
                wm_checkpoint=wm, backend=backend)
    i, f = res.initial, res.final
    typer.echo(f"trained {res.iterations} iterations → {res.run_dir}")
    _echo_evaluations(i, f)
    for p in res.exported:
        typer.echo(f"exported {p}")


def _echo_evaluations(i: dict, f: dict) -> None:
    typer.echo(f"mean return {i['mean_return']:.2f} → {f['mean_return']:.2f}; mean episode length "
               f"{i['mean_length_steps']:.1f} → {f['mean_length_steps']:.1f} steps")


def _launch_distributed(nproc, labels_dir, clip, out, num_envs, iterations, device, seed, resume, save_interval,
                        env_cfg, wm, backend) -> None:
    """``--nproc N``: the same training in N torchrun processes (``wmtrain.launch``); rank 0 writes the run."""
    import json
    from dataclasses import asdict

    import torch

    from wmlabel.errors import InputError
    from wmtrain.launch import launch
    from wmtrain.ppo import PPOConfig, checkpoints

    if device.startswith("cuda") and torch.cuda.device_count() < nproc:
        raise InputError(f"--nproc {nproc} needs {nproc} GPUs, this machine has {torch.cuda.device_count()}", device)
    existing = checkpoints(out) if out.exists() else []
    if existing and not resume:
        raise InputError(f"already holds checkpoints ({existing[-1].name}); pass --resume to continue or pick "
                         "another --out", out)
    if resume and not existing:
        raise InputError("has no checkpoint to resume from", out)
    kwargs = dict(labels_dir=str(labels_dir), clip_id=clip, run_dir=str(out), num_envs=num_envs, iterations=iterations,
                  device=device, seed=seed, resume=resume, env_cfg=None if resume else env_cfg.to_dict(),
                  ppo_cfg=None if resume else asdict(PPOConfig(save_interval=save_interval)),
                  wm_checkpoint=str(wm) if wm else None, backend=backend)
    rc = launch(nproc, kwargs)
    if rc != 0:
        raise InputError(f"distributed training failed (torchrun exit code {rc}); see the ranks' messages above", out)
    summary = json.loads((out / "summary.json").read_text())
    i, f = summary["initial"], summary["final"]
    typer.echo(f"trained {summary['iterations_total']} iterations on {nproc} processes → {out}")
    _echo_evaluations(i, f)
