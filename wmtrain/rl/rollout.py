"""Deterministic roll-outs of a policy in the tracking environment: batch evaluation and one recorded episode."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


def evaluate(env, policy, num_steps: int) -> dict:
    """Roll ``policy`` (obs TensorDict → actions) for ``num_steps`` control steps in every environment.

    Returns mean return and length of the episodes that ended (fall or clip end) plus those still
    running at the end (counted as they stand), the fall fraction and the number of episodes."""
    N = env.num_envs
    ret = np.zeros(N)
    length = np.zeros(N)
    returns, lengths, falls = [], [], 0
    obs = env.reset()
    with torch.inference_mode():
        for _ in range(num_steps):
            obs, rew, dones, extras = env.step(policy(obs))
            ret += rew.cpu().numpy()
            length += 1
            done = dones.cpu().numpy().astype(bool)
            tout = extras["time_outs"].cpu().numpy().astype(bool)
            falls += int((done & ~tout).sum())
            for i in np.nonzero(done)[0]:
                returns.append(ret[i])
                lengths.append(length[i])
            ret[done] = 0.0
            length[done] = 0
    returns += list(ret[length > 0])
    lengths += list(length[length > 0])
    return {
        "mean_return": float(np.mean(returns)),
        "mean_length_steps": float(np.mean(lengths)),
        "fall_episodes": falls,
        "episodes": len(returns),
        "steps": num_steps,
    }


@dataclass
class Rollout:
    """One environment's roll-out: qpos per control step (the first is the start state) and rewards."""

    qpos: np.ndarray  # (S+1, nq)
    ref_step: np.ndarray  # (S+1,)
    rewards: np.ndarray  # (S,)
    fell_at: int | None  # step index of a fall, None when the clip was tracked to its end


def rollout_policy(policy, env, num_steps: int | None = None) -> Rollout:
    """Run env 0 of ``env`` deterministically from a reset until its first episode ends (or ``num_steps``)."""
    num_steps = num_steps or env.max_episode_length
    obs = env.reset()
    qpos, steps, rewards, fell = [env.qpos[0].copy()], [int(env.ref_step[0])], [], None
    with torch.inference_mode():
        for k in range(num_steps):
            obs, rew, dones, extras = env.step(policy(obs))
            rewards.append(float(rew[0]))
            if bool(dones[0]):
                if not bool(extras["time_outs"][0]):
                    fell = k
                break
            qpos.append(env.qpos[0].copy())
            steps.append(int(env.ref_step[0]))
    return Rollout(np.array(qpos), np.array(steps), np.array(rewards), fell)
