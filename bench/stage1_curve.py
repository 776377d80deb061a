"""Stage-1 learning curves from outside: every checkpoint of one or more ``wmtrain ppo`` runs evaluated as
``wmtrain eval`` judges it, against env steps and wall seconds, with each run's time split.

    python bench/stage1_curve.py RUN [RUN ...] [--task sit] [--trials 20] [--seed 2000] [--png curves.png]
                                 [--names "with the ankle law,without"]

For each run: seconds per iteration split into collection and PPO update (the run's TensorBoard
``Performance/collection_time`` / ``learning_time``), env steps per second and the update's share of the
iteration; then, per checkpoint ``model_<it>.pt``, the env steps and wall seconds it took to reach and its
success and mean survival on the task's three conditions (``--trials`` fresh randomised trials per condition,
evaluation seeds from ``--seed``, never a training seed). The final checkpoint's row is the run's result; the
best row is printed beside it, so that a run that loses what it learned shows as the distance between them.
``--png`` draws success on the middle condition against env steps and against wall seconds, one line per run.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from train import checkpoint_success, scalars  # bench/train.py: TensorBoard scalars, every checkpoint evaluated


def timing(run_dir: Path, steps_per_iteration: int) -> dict:
    """Median seconds per iteration (collection, update), env steps/s and update share of a run; cumulative wall
    seconds after each iteration."""
    s = scalars(run_dir)
    col, upd = s["Performance/collection_time"][1], s["Performance/learning_time"][1]
    it_s = col + upd
    return {"collection_s": float(np.median(col)), "update_s": float(np.median(upd)),
            "env_steps_per_s": float(steps_per_iteration / np.median(it_s)),
            "update_share": float(np.median(upd / it_s)), "wall_s": np.cumsum(it_s)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--task", default="sit")
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--seed", type=int, default=2000)
    p.add_argument("--png", type=Path, default=None)
    p.add_argument("--names", default=None, help="comma-separated legend names, one per run (default: folder names)")
    a = p.parse_args(argv)
    from wmtrain.runs import read_run

    names = a.names.split(",") if a.names else [r.name for r in a.runs]
    if len(names) != len(a.runs):
        p.error("--names needs one name per run")
    curves = {}
    for run, name in zip(a.runs, names):
        saved = read_run(run)
        per_it = int(saved["num_envs"]) * int(saved["ppo"]["num_steps_per_env"])
        t = timing(run, per_it)
        print(f"\n{run.name}: {saved['num_envs']} envs, {per_it} env steps per iteration; collection "
              f"{t['collection_s']:.2f} s + update {t['update_s']:.2f} s per iteration (medians), "
              f"{t['env_steps_per_s']:.0f} env steps/s, update share {t['update_share']:.2f}", flush=True)
        with tempfile.TemporaryDirectory() as scratch:
            rows = checkpoint_success(run, a.task, a.trials, Path(scratch), seed=a.seed)
        print(f"{'iteration':>9} {'env steps':>10} {'wall s':>7}  success E1 / E2 / E3   survival E1 / E2 / E3")
        for r in rows:
            it = r["iteration"]
            r["env_steps"] = (it + 1) * per_it
            r["wall_s"] = float(t["wall_s"][min(it, len(t["wall_s"]) - 1)])
            print(f"{it:>9} {r['env_steps'] / 1e6:>9.2f}M {r['wall_s']:>7.0f}  "
                  f"{r['success_E1']:.2f} / {r['success_E2']:.2f} / {r['success_E3']:.2f}      "
                  f"{r['steps_E1']:.0f} / {r['steps_E2']:.0f} / {r['steps_E3']:.0f}", flush=True)
        final = rows[-1]
        best = max(rows, key=lambda r: r["success_E2"])
        print(f"final (iteration {final['iteration']}) E2 {final['success_E2']:.2f}; best (iteration "
              f"{best['iteration']}) {best['success_E2']:.2f}; distance {best['success_E2'] - final['success_E2']:.2f}")
        curves[name] = rows
    if a.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
        for name, rows in curves.items():
            x_steps = [r["env_steps"] / 1e6 for r in rows]
            x_wall = [r["wall_s"] / 60 for r in rows]
            y = [r["success_E2"] for r in rows]
            axes[0].plot(x_steps, y, marker="o", label=name)
            axes[1].plot(x_wall, y, marker="o", label=name)
        axes[0].set_xlabel("env steps (millions)")
        axes[1].set_xlabel("stage-1 wall time (min)")
        axes[0].set_ylabel(f"success, middle condition ({a.trials} trials)")
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(a.png, dpi=110)
        print(f"plot: {a.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
