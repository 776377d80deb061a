"""Why the paper's action form cannot start learning from reference-state starts: zero actions, no training.

    python bench/stage1_start.py LABELS [--clip demo_sit_025cm] [--num-envs 64] [--steps 60]

Rolls the zero action (the mean of the untrained policy) in the training environment of ``wmtrain ppo`` —
reference-state starts (adaptive sampler, half from the first frame), randomisation on, no pushes — for each
combination of the action form (q* = q_default + 0.25 a, the paper's; or residual, q* = q̂_t + 0.25 a) and the
termination thresholds (the learning aids' tight start, 0.15 m / 0.5 rad, or the final 0.25 m / 0.8 rad), and
prints the mean length of the episodes that ended, the share of episodes ended by a termination within
``--steps`` control steps, and which test fired first (root height error or tilt).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
import torch


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("labels", type=Path)
    p.add_argument("--clip", default="demo_sit_025cm")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=60)
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    from wmtrain.env import curriculum as cur
    from wmtrain.env import observations as obs_mod
    from wmtrain.env.config import EnvConfig, PushConfig
    from wmtrain.runs import make_env

    print(f"{'action form':<12} {'thresholds':<16} {'mean length':>11} {'terminated':>10} {'height first':>12} "
          f"{'tilt first':>10}")
    for residual in (False, True):
        for tight in (True, False):
            cfg = EnvConfig(residual_actions=residual, pushes=PushConfig(enabled=False)).with_training_aids(10**9)
            if not tight:
                cfg = dataclasses.replace(cfg, terminations=dataclasses.replace(
                    cfg.terminations, root_height_error_start_m=None, tilt_error_start_rad=None))
            env = make_env(a.labels, a.clip, cfg, a.num_envs, "cpu", 0)
            h_lim, t_lim = cur.termination_thresholds(cfg.terminations, env.progress)
            errors = {}
            terminated = env._terminated

            def recording(env=env, terminated=terminated, errors=errors):
                k = np.minimum(env.ref_step, env.ref_last)
                g = obs_mod.projected_gravity(env.qpos[:, 3:7])
                errors["height"] = np.abs(env.qpos[:, 2] - env.reference.root_pos_m[k, 2])
                errors["tilt"] = np.arccos(np.clip((g * env.ref_proj_gravity[k]).sum(axis=1), -1.0, 1.0))
                return terminated()

            env._terminated = recording
            length = np.zeros(env.num_envs)
            lengths, height_first, tilt_first = [], 0, 0
            zero = torch.zeros(env.num_envs, env.num_actions)
            for _ in range(a.steps):
                _, _, done, extras = env.step(zero)
                length += 1
                d = done.numpy().astype(bool) & ~extras["time_outs"].numpy().astype(bool)
                for i in np.nonzero(d)[0]:
                    lengths.append(length[i])
                length[done.numpy().astype(bool)] = 0
                if d.any():
                    h_err, tilt = errors["height"], errors["tilt"]
                    height_first += int((h_err[d] > h_lim).sum())
                    tilt_first += int(((tilt[d] > t_lim) & ~(h_err[d] > h_lim)).sum())
            n = max(len(lengths), 1)
            print(f"{'residual' if residual else 'paper':<12} {f'{h_lim:.2f} m / {t_lim:.1f} rad':<16} "
                  f"{np.mean(lengths) if lengths else float('nan'):11.1f} {len(lengths) / a.num_envs:10.2f} "
                  f"{height_first / n:12.2f} {tilt_first / n:10.2f}")
            env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
