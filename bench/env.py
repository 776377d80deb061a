"""Environment steps/s of the G1 tracking environment, physics settings before/after, and the evidence
that the faster settings leave the dynamics unchanged where the task needs them.

    python bench/env.py [--num-envs 64] [--steps 100] [--repeats 3] [--labels DIR]
    python bench/env.py --backend warp --device cuda --num-envs 4096

CPU back end: for each physics setting (``legacy`` = MuJoCo's solver defaults with the MJCF's 7 sole
capsules per foot; the shipped ``EnvConfig().physics``; any variant below) it prints control steps/s of
the whole vectorised environment (domain randomisation and pushes on, random actions, MuJoCo's threaded
rollout), measured in interleaved repeats within one run so that a loaded machine slows all alike.
Then it rolls two scenarios with each setting from the same start and prints how far the trajectories
drift apart (root position, joint angles): *standing* (the default pose held by the servos with the root
steadied by the assistive wrench, feet loaded) and *sitting onto the chair* (the demo's sit clip replayed
as residual targets with the same root assistance, pelvis landing on the 0.25 m chair), when ``--labels``
holds ``demo_sit_025cm``. Trajectories of a held humanoid are sensitive: the first row of each scenario is the
legacy settings again with every start joint angle nudged by at most 1e-4 rad, the drift that alone causes.
Last, closed loop on the sit clip (randomisation on as drawn in training, no pushes, 48 seeded environments):
how long the robot stands with zero residual actions, and with a two-term ankle feedback (ankle pitch target
+= 0.25 rad × 10 × the root tilt error g_x − ĝ_x, hip pitch −0.12 rad) — a balance task the physics settings
must not change. ``--backend warp`` measures the MuJoCo Warp back end instead.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

SETTINGS = {
    "legacy": dict(
        iterations=100,
        ls_iterations=50,
        tolerance=1e-8,
        cone="pyramidal",
        foot_geoms="capsules",
        foot_box_contacts=True,
    ),
    "box_feet": dict(foot_geoms="box"),
    "box_feet_tol1e-6": dict(foot_geoms="box", tolerance=1e-6, iterations=20, ls_iterations=10),
    "capsules_elliptic": dict(foot_geoms="capsules", cone="elliptic"),
}


NOISE_FLOOR = "legacy, start ±1e-4 rad"


def physics(name: str):
    from wmtrain.env.config import PhysicsConfig

    if name == "shipped":
        return PhysicsConfig()
    return PhysicsConfig(**SETTINGS[name])


def throughput(ref, profile, phys, num_envs: int, steps: int, stepping: str = "rollout") -> float:
    from wmtrain.env.config import EnvConfig
    from wmtrain.env.vec_env import G1TrackingEnv

    env = G1TrackingEnv(ref, EnvConfig(physics=phys, stepping=stepping), num_envs=num_envs, seed=0, profile=profile)
    rng = np.random.default_rng(0)
    acts = [torch.as_tensor(rng.normal(0, 0.3, (num_envs, profile.num_dof)), dtype=torch.float32) for _ in range(steps)]
    for a in acts[:10]:
        env.step(a)
    t = time.perf_counter()
    for a in acts:
        env.step(a)
    dt = time.perf_counter() - t
    env.close()
    return num_envs * steps / dt


def held_rollout(
    ref, profile, phys, steps: int, residual: bool, init_noise_rad: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(root positions (S, 3) m, joint angles (S, K) rad) of one quiet environment with zero actions and the
    root assistance at full strength; ``residual`` True tracks the reference pose, False holds the default;
    ``init_noise_rad`` perturbs the start's joint angles (uniform, seeded) to measure how sensitive the
    trajectory itself is."""
    from wmtrain.env.config import AssistConfig, CurriculumConfig, EnvConfig, PushConfig, RandomizationConfig
    from wmtrain.env.vec_env import G1TrackingEnv

    cfg = EnvConfig(
        physics=phys,
        stepping="loop",
        randomization=RandomizationConfig(enabled=False),
        pushes=PushConfig(enabled=False),
        reference_state_init=False,
        init_noise_joint_rad=init_noise_rad,
        residual_actions=residual,
        assist=AssistConfig(enabled=True),
        curriculum=CurriculumConfig(steps=10**9),
    )
    cfg = dataclasses.replace(
        cfg, terminations=dataclasses.replace(cfg.terminations, root_height_error_m=10.0, tilt_error_rad=10.0)
    )
    env = G1TrackingEnv(ref, cfg, num_envs=1, seed=0, profile=profile)
    root, q = [], []
    for _ in range(min(steps, ref.num_steps - 2)):
        env.step(torch.zeros(1, profile.num_dof))
        root.append(env.qpos[0, :3].copy())
        q.append(env.qpos[0, env.qpos_adr].copy())
    env.close()
    return np.array(root), np.array(q)


def compare_dynamics(
    name: str, ref, profile, settings: list[str], residual: bool, chair_box: str | None = None
) -> None:
    base_root, base_q = held_rollout(ref, profile, physics("legacy"), 10**6, residual)
    print(f"  {name} ({len(base_root)} control steps; final pelvis z {base_root[-1, 2]:.3f} m with legacy settings):")
    # The noise floor: legacy settings again, every start joint angle moved by at most 1e-4 rad (0.006°).
    for s in [NOISE_FLOOR] + settings:
        floor = s == NOISE_FLOOR
        phys = physics("legacy" if floor else s)
        root, q = held_rollout(ref, profile, phys, 10**6, residual, init_noise_rad=1e-4 if floor else 0.0)
        d_root = np.linalg.norm(root - base_root, axis=1)
        d_q = np.abs(q - base_q)
        print(
            f"    {s:>22} vs legacy: root max {d_root.max() * 1000:6.2f} mm, mean {d_root.mean() * 1000:6.2f} mm; "
            f"joints max {np.degrees(d_q.max()):5.2f}°, mean {np.degrees(d_q.mean()):5.3f}°; "
            f"final pelvis z {root[-1, 2]:.3f} m"
        )


def closed_loop(ref, profile, phys, num_envs: int = 48) -> list[tuple[float, float]]:
    """(mean survival in control steps, share that stood the whole clip) with zero residual actions and with the
    ankle feedback of the module docstring: randomisation on, pushes off, falls judged by the robot."""
    from stage1_probe import survival

    from wmtrain.env.config import EnvConfig, PushConfig
    from wmtrain.env.vec_env import G1TrackingEnv

    cfg = dataclasses.replace(
        EnvConfig(residual_actions=True, physics=phys).evaluation(), pushes=PushConfig(enabled=False)
    )
    env = G1TrackingEnv(ref, cfg, num_envs=num_envs, seed=3, profile=profile)
    hip = [i for i, n in enumerate(profile.joint_names) if "hip_pitch" in n]

    def law(gain: float, hip_action: float):
        def policy(_obs):
            a = np.zeros((num_envs, profile.num_dof))
            a[:, env.ankle_pitch_ids] = gain * env.forward_tilt_error()[:, None]
            a[:, hip] = hip_action
            return torch.as_tensor(a, dtype=torch.float32)

        return policy

    out = [survival(env, law(gain, hip_action)) for gain, hip_action in ((0.0, 0.0), (10.0, -0.47))]
    env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--labels", type=Path, default=None, help="A labels directory with demo_sit_025cm (for the sit comparison)."
    )
    ap.add_argument("--backend", choices=("cpu", "warp"), default="cpu")
    ap.add_argument("--device", default="cpu", help="torch/Warp device of the warp back end")
    args = ap.parse_args()

    from conftest import standing_motion

    from wmlabel.robots import get_profile
    from wmlabel.scene import preset
    from wmtrain.env.config import EnvConfig
    from wmtrain.env.reference import load_reference, reference_from_motion

    torch.set_num_threads(1)
    profile = get_profile("g1_23dof")
    stand = reference_from_motion(standing_motion(profile, 500, 50.0), profile, 0.02, preset("chair"))
    print(
        f"cores: {os.cpu_count()}; load average {os.getloadavg()[0]:.2f} "
        "(the machine may be shared: compare figures within this run)"
    )
    if args.backend == "warp":
        warp_throughput(stand, profile, args)
        return
    shipped = EnvConfig().physics
    print(f"shipped physics: {shipped}")
    names = ["legacy", "shipped"] + [s for s in SETTINGS if s != "legacy" and physics(s) != shipped]
    sps = {n: [] for n in names}
    for _ in range(args.repeats):
        for n in names:
            sps[n].append(throughput(stand, profile, physics(n), args.num_envs, args.steps))
    for n in names:
        v = np.array(sps[n])
        print(
            f"{n:>18}: {np.median(v):7.0f} env steps/s (median of {len(v)}; min {v.min():.0f}, max {v.max():.0f}; "
            f"{args.num_envs} envs)"
        )
    print(f"speed-up shipped/legacy: {np.median(sps['shipped']) / np.median(sps['legacy']):.2f}x")
    print("dynamics against legacy (quiet, root assisted, zero actions):")
    compare_dynamics("standing", stand, profile, names[1:], residual=False)
    if args.labels is not None:
        sit = load_reference(args.labels, "demo_sit_025cm", profile, 0.02)
        compare_dynamics("sitting onto the 0.25 m chair", sit, profile, names[1:], residual=True)
        print("closed loop on the sit clip (randomisation on, no pushes, 48 environments):")
        for n in ["legacy"] + names[1:]:
            (z_life, z_full), (f_life, f_full) = closed_loop(sit, profile, physics(n))
            print(
                f"    {n:>22}: zero actions stand {z_life:5.1f} steps (whole clip {z_full:.2f}); ankle feedback "
                f"{f_life:5.1f} steps (whole clip {f_full:.2f})"
            )
    print(f"peak memory (ru_maxrss): {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


def warp_throughput(ref, profile, args) -> None:
    from wmtrain.env.config import EnvConfig
    from wmtrain.env.vec_env import G1TrackingEnv

    t0 = time.perf_counter()
    env = G1TrackingEnv(
        ref, EnvConfig(), num_envs=args.num_envs, seed=0, profile=profile, device=args.device, backend="warp"
    )
    print(f"warp: model upload + first kernels {time.perf_counter() - t0:.1f} s (device {env.physics.device})")
    rng = np.random.default_rng(0)
    acts = [
        torch.as_tensor(rng.normal(0, 0.3, (args.num_envs, profile.num_dof)), dtype=torch.float32, device=args.device)
        for _ in range(args.steps)
    ]
    for a in acts[:10]:
        env.step(a)
    t = time.perf_counter()
    for a in acts:
        env.step(a)
    dt = time.perf_counter() - t
    print(
        f"warp: {args.num_envs * args.steps / dt:8.0f} env steps/s ({args.num_envs} envs, "
        f"{dt / args.steps * 1e3:.2f} ms per vector step)"
    )
    if env.physics.device.startswith("cuda"):
        import warp as wp

        dev = wp.get_device(env.physics.device)
        print(
            f"    GPU memory in use: {(dev.total_memory - dev.free_memory) / 2**30:.2f} GiB "
            f"of {dev.total_memory / 2**30:.1f} GiB"
        )
    env.close()


if __name__ == "__main__":
    main()
