"""Stage-1 probe: how fast a PPO setting learns to stand and sit, evaluated every few iterations.

    python bench/stage1_probe.py LABELS --out DIR [--clip demo_sit_025cm] [--iterations 300]
        [--chunk 50] [--num-envs 64] [--init-std 0.2] [--noise-correlation 0.9] [--kl-stop 1.5] [--critic-lr 1e-3]
        [--critic-dims 256-128-64] [--ankle-feedback 2.5]
        [--start adaptive|start|uniform] [--first-frame-ratio 0.5] [--assist] [--privileged-domain]
        [--no-randomization] [--pushes] [--eval-pushes] [--feet box|capsules] [--history 4] [--seed 0]

Trains like ``wmtrain ppo LABELS --clip ID --aids --residual --gains asap`` with the settings given (each maps to
one config field: ``PPOConfig.init_std`` / ``noise_correlation`` / ``learning_rate`` / ``kl_stop`` /
``critic_learning_rate`` / ``critic_hidden_dims``,
``EnvConfig.ankle_tilt_feedback`` / ``privileged_domain`` / ``history_steps``, ``StartSamplingConfig.mode`` /
``first_frame_ratio``, ``assist.enabled``,
``PhysicsConfig.foot_geoms``) and every ``--chunk`` iterations evaluates the deterministic policy as ``wmtrain eval``
judges it: from the clip's first frame, falls judged by the robot, no assistance, no curriculum — 32 randomised
environments (the paper's table; pushes with ``--eval-pushes``) and one nominal robot. Prints one row per
evaluation (mean steps survived of the clip, share that stood the whole clip) and writes DIR/probe.json.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("labels", type=Path)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--clip", action="append", default=None, help="clip id (repeatable; default demo_sit_025cm)")
    p.add_argument("--iterations", type=int, default=300)
    p.add_argument("--chunk", type=int, default=50, help="iterations between evaluations")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--init-std", type=float, default=0.2)
    p.add_argument("--noise-correlation", type=float, default=0.9)
    p.add_argument("--lr", type=float, default=None)
    p.add_argument("--kl-stop", type=float, default=None, help="PPOConfig.kl_stop (0: rsl_rl's update, every epoch)")
    p.add_argument("--critic-lr", type=float, default=None, help="PPOConfig.critic_learning_rate (0: the actor's)")
    p.add_argument("--critic-dims", default=None, help="PPOConfig.critic_hidden_dims, e.g. 256-128-64")
    p.add_argument("--ankle-feedback", type=float, default=0.0)
    p.add_argument("--start", choices=("adaptive", "start", "uniform"), default="adaptive")
    p.add_argument("--first-frame-ratio", type=float, default=0.5)
    p.add_argument("--assist", action="store_true", help="the assistive wrench, faded by time")
    p.add_argument("--privileged-domain", action="store_true")
    p.add_argument("--no-randomization", action="store_true", help="train on the nominal robot")
    p.add_argument("--pushes", action="store_true", help="random pushes in training")
    p.add_argument("--eval-pushes", action="store_true", help="random pushes in the randomised evaluation")
    p.add_argument("--feet", choices=("box", "capsules"), default="box")
    p.add_argument("--history", type=int, default=4)
    p.add_argument("--threads", type=int, default=0, help="physics threads (0: all cores)")
    return p.parse_args(argv)


def _configs(a):
    from wmtrain.env.config import EnvConfig, PhysicsConfig, PushConfig, RandomizationConfig
    from wmtrain.rl.config import PPOConfig

    cfg = EnvConfig(gains="asap", residual_actions=True, history_steps=a.history, num_threads=a.threads,
                    ankle_tilt_feedback=a.ankle_feedback, privileged_domain=a.privileged_domain,
                    physics=PhysicsConfig(foot_geoms=a.feet), pushes=PushConfig(enabled=a.pushes),
                    randomization=RandomizationConfig(enabled=not a.no_randomization))
    cfg = cfg.with_training_aids(a.iterations * PPOConfig().num_steps_per_env, assist=a.assist)
    cfg = dataclasses.replace(cfg, start=dataclasses.replace(cfg.start, mode=a.start,
                                                             first_frame_ratio=a.first_frame_ratio))
    ppo = {"init_std": a.init_std, "noise_correlation": a.noise_correlation, "save_interval": 10**6}
    if a.lr is not None:
        ppo["learning_rate"] = a.lr
    if a.kl_stop is not None:
        ppo["kl_stop"] = a.kl_stop
    if a.critic_lr is not None:
        ppo["critic_learning_rate"] = a.critic_lr
    if a.critic_dims:
        ppo["critic_hidden_dims"] = tuple(int(h) for h in a.critic_dims.split("-"))
    return cfg, PPOConfig(**ppo)


def survival(env, policy) -> tuple[float, float]:
    """(mean control steps survived from the clip's first frame, share that stood the whole clip) of ``policy``
    (observations → actions), falls as ``env``'s terminations judge them."""
    obs = env.reset()
    alive, life = np.ones(env.num_envs, bool), np.zeros(env.num_envs)
    with torch.inference_mode():
        for _ in range(env.max_episode_length - 1):
            obs, _, done, extras = env.step(policy(obs))
            life += alive
            alive &= ~(done.cpu().numpy().astype(bool) & ~extras["time_outs"].cpu().numpy().astype(bool))
    return float(life.mean()), float(alive.mean())


def main(argv: list[str] | None = None) -> int:
    a = _parse(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from wmtrain.env.config import PushConfig, RandomizationConfig
    from wmtrain.rl.training import seed_everything
    from wmtrain.runs import eval_env_config, make_env, make_runner

    clips = a.clip or ["demo_sit_025cm"]
    cfg, ppo = _configs(a)
    seed_everything(a.seed, "cpu", 1)
    env = make_env(a.labels, clips if len(clips) > 1 else clips[0], cfg, a.num_envs, "cpu", a.seed)
    ev = eval_env_config(cfg)
    randomised = dataclasses.replace(ev, randomization=RandomizationConfig(),
                                     pushes=dataclasses.replace(cfg.pushes, enabled=a.eval_pushes))
    nominal = dataclasses.replace(ev, randomization=RandomizationConfig(enabled=False),
                                  pushes=PushConfig(enabled=False))
    eval_dr = make_env(a.labels, clips[0], randomised, 32, "cpu", 10_000 + a.seed)
    eval_nominal = make_env(a.labels, clips[0], nominal, 1, "cpu", 10_000 + a.seed)
    a.out.mkdir(parents=True, exist_ok=True)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = make_runner(env, ppo, a.out, "cpu", quiet=True)
    rows, t0, done = [], time.perf_counter(), 0
    print(f"{'it':>5} {'wall s':>7} {'survived (DR)':>14} {'whole clip':>10} {'survived (nominal)':>18} {'std':>6}")
    while True:
        policy = runner.get_inference_policy("cpu")
        life, full = survival(eval_dr, policy)
        life0, _ = survival(eval_nominal, policy)
        runner.alg.train_mode()
        std = float(runner.alg.actor.distribution.std_param.detach().mean())  # std_type "scalar" (runner_config)
        rows.append({"iteration": done, "wall_s": time.perf_counter() - t0, "survived_steps": life,
                     "whole_clip": full, "survived_steps_nominal": life0, "policy_std": std})
        print(f"{done:5d} {rows[-1]['wall_s']:7.0f} {life:14.1f} {full:10.2f} {life0:18.0f} {std:6.3f}", flush=True)
        (a.out / "probe.json").write_text(json.dumps({"args": {k: str(v) for k, v in vars(a).items()},
                                                      "clip_steps": eval_dr.max_episode_length, "rows": rows},
                                                     indent=1))
        if done >= a.iterations:
            break
        with contextlib.redirect_stdout(io.StringIO()):
            runner.learn(min(a.chunk, a.iterations - done), init_at_random_ep_len=False)
        done = min(done + a.chunk, a.iterations)
    for e in (env, eval_dr, eval_nominal):
        e.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
