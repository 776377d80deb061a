"""Cost of the WM in the loop: environment control steps per second with and without the WM gate.

    python bench/finetune.py [--num-envs 32] [--steps 100] [--wm CHECKPOINT]

Without ``--wm`` an untrained WM of the paper's size (LSTM 256-256, FC 64) is used: the cost does not depend
on the weights. Prints env steps/s (control steps × environments per second) and peak memory.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import torch


def _paper_size_wm(path: Path, profile) -> Path:
    from wmtrain.wm.checkpoint import save_checkpoint
    from wmtrain.wm.config import WMConfig
    from wmtrain.wm.model import build_model

    cfg = WMConfig()
    model = build_model(cfg, profile.num_dof)
    save_checkpoint(
        path,
        {
            "config": cfg.to_dict(),
            "model_state": model.state_dict(),
            "optimizer_state": None,
            "epoch": 0,
            "robot": profile.name,
            "joint_names": list(profile.joint_names),
            "timestep_hz": 50.0,
            "split": {},
            "best": {},
            "version": 1,
        },
    )
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--wm", type=Path, default=None)
    a = ap.parse_args()
    torch.set_num_threads(1)

    import sys

    from wmlabel.robots import get_profile
    from wmlabel.scene import preset
    from wmtrain.env.config import EnvConfig
    from wmtrain.env.reference import reference_from_motion
    from wmtrain.env.vec_env import G1TrackingEnv
    from wmtrain.wm_gate import WMGate

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from conftest import standing_motion

    p = get_profile("g1_23dof")
    cfg = EnvConfig()
    ref = reference_from_motion(standing_motion(p, 400), p, cfg.control_dt_s, preset("chair"))
    wm_path = a.wm or _paper_size_wm(Path(tempfile.mkdtemp()) / "wm.pt", p)
    N = a.num_envs
    for label, use_wm in (("no WM", False), ("WM gate", True)):
        hooks = (
            WMGate.from_checkpoint(wm_path, N, joint_names=p.joint_names, control_dt_s=cfg.control_dt_s).hooks()
            if use_wm
            else {}
        )
        env = G1TrackingEnv(ref, cfg, num_envs=N, seed=0, profile=p, **hooks)
        act = torch.zeros(N, p.num_dof)
        env.step(act)
        t = time.perf_counter()
        for _ in range(a.steps):
            env.step(act)
        dt = time.perf_counter() - t
        env.close()
        print(
            f"{label:8s}: {a.steps * N / dt:8.0f} env steps/s ({1000 * dt / a.steps:.2f} ms per control step, {N} envs)"
        )
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
