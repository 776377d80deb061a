"""The end-to-end CPU recipe for the sit task, within a wall-clock budget: WM fit, stage 1 (baseline), WM w/o ft,
stage 2 (WM fine-tuning), the paper's evaluation on chairs of 0.20 / 0.25 / 0.30 m, learning curves and tables.

    python bench/train.py [--minutes 60] [--work runs/train_bench] [--labels DIR] [--docs docs]

Every step is the ``wmtrain`` command a user would type (printed before it runs):

    wmlabel demo --out WORK/demo                                   (only without --labels)
    wmtrain fit LABELS --out WORK/wm --epochs E
    wmtrain ppo LABELS --clip demo_sit_025cm --clip demo_sit_020cm --clip demo_sit_030cm --num-envs 256 \\
        --out WORK/baseline --iterations N1 --aids --residual --gains asap --ankle-feedback 2.5 --no-pushes
    wmtrain ppo ... --out WORK/wm_no_ft --iterations N2 --wm WORK/wm/best.pt
    wmtrain finetune WORK/baseline --wm WORK/wm/best.pt --out WORK/wm_ft --iterations N3
    wmtrain eval WORK/baseline --compare WORK/wm_no_ft --compare WORK/wm_ft --task sit --trials 50 --out WORK/eval

The iteration counts come from the budget: a short calibration measures seconds per PPO iteration on this
machine now (it may be shared), and stage 1, WM w/o ft and fine-tuning get the shares ``--shares`` of what is
left after the fixed steps. Between steps every baseline checkpoint is evaluated on the three chairs with
``--checkpoint-trials`` trials each (success at checkpoints). Writes WORK/curves.png (return, episode length,
falls, assistance, success at checkpoints, where the falls happen), WORK/tables.md (the paper's two tables,
per-condition success, wall times, the commands) and WORK/recipe.json; with ``--docs DIR`` copies the PNG to
DIR/images/train_curves.png and the tables to DIR/train_tables.md.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

CLIPS = ("demo_sit_025cm", "demo_sit_020cm", "demo_sit_030cm")
STEPS_PER_ITERATION = 24  # PPOConfig.num_steps_per_env
CALIBRATION_MARGIN = 1.35  # planned / calibrated seconds per iteration (see run_steps)


class Clock:
    """Wall time against the budget, and what each step took."""

    def __init__(self, minutes: float):
        self.t0 = time.time()
        self.budget_s = minutes * 60.0
        self.steps: dict[str, float] = {}

    def left_s(self) -> float:
        return self.budget_s - (time.time() - self.t0)

    def run(self, name: str, cmd: list[str], env: dict) -> None:
        print(f"\n$ {' '.join(cmd)}", flush=True)
        t = time.time()
        subprocess.run(cmd, check=True, env=env)
        self.steps[name] = time.time() - t
        print(f"[{name}: {self.steps[name]:.0f} s; {self.left_s() / 60:.1f} min of the budget left]", flush=True)


def seconds_per_iteration(
    labels: Path, clips: list[str], num_envs: int, work: Path, threads: int, ankle_feedback: float
) -> float:
    """Seconds per PPO iteration (collection + update) of stage 1 on this machine now: 3 iterations timed."""
    import contextlib
    import io

    import torch

    from wmtrain.env.config import EnvConfig, PushConfig
    from wmtrain.ppo import PPOConfig, make_env, make_runner

    torch.set_num_threads(threads)
    cfg = EnvConfig(residual_actions=True, ankle_tilt_feedback=ankle_feedback,
                    pushes=PushConfig(enabled=False)).with_training_aids(1000)
    env = make_env(labels, clips if len(clips) > 1 else clips[0], cfg, num_envs, "cpu", 0)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = make_runner(env, PPOConfig(save_interval=10**6), work / "calibration", "cpu")
        runner.learn(1)
        t = time.time()
        runner.learn(3)
    env.close()
    shutil.rmtree(work / "calibration", ignore_errors=True)
    return (time.time() - t) / 3


def scalars(run_dir: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """TensorBoard scalars of an rsl_rl run: tag → (iterations, values)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    acc.Reload()
    out = {}
    for tag in acc.Tags()["scalars"]:
        ev = acc.Scalars(tag)
        out[tag] = (np.array([e.step for e in ev]), np.array([e.value for e in ev]))
    return out


def checkpoint_success(run_dir: Path, trials: int, work: Path) -> list[dict]:
    """Success per chair of every checkpoint of a run: each checkpoint alone in a scratch run directory."""
    from wmtrain.evaluate.protocol import ProtocolConfig, evaluate_run
    from wmtrain.ppo import checkpoints

    rows = []
    for ck in checkpoints(run_dir):
        it = int(ck.stem.split("_")[1])
        tmp = work / "ckpt_eval" / f"{run_dir.name}_{it}"
        tmp.mkdir(parents=True, exist_ok=True)
        shutil.copy(run_dir / "run.json", tmp / "run.json")
        if not (tmp / ck.name).exists():
            os.symlink(ck.resolve(), tmp / ck.name)
        recs = evaluate_run(
            tmp, "sit", ProtocolConfig(trials=trials, num_envs=trials, record_trials=0), experiment=f"it{it}"
        )
        row = {"iteration": it, "env_steps": (it + 1) * STEPS_PER_ITERATION}
        for i in range(3):
            cond = [r for r in recs if r.condition_index == i]
            row[f"success_E{i + 1}"] = float(np.mean([r.success for r in cond]))
            row[f"fell_E{i + 1}"] = float(np.mean([r.fell for r in cond]))
            row[f"steps_E{i + 1}"] = float(np.mean([r.steps for r in cond]))
        rows.append(row)
        print(
            f"  checkpoint {it}: success {[round(row[f'success_E{i + 1}'], 2) for i in range(3)]}, "
            f"mean survival {[round(row[f'steps_E{i + 1}']) for i in range(3)]} steps",
            flush=True,
        )
    return rows


def best_checkpoint_reading(run_dir: Path, ckpt: list[dict], trials: int, work: Path, seed: int = 1000) -> dict:
    """The checkpoint with the best 0.25 m success in ``ckpt`` (ties: the best mean over the chairs), evaluated
    again with ``trials`` fresh trials per chair (seeds from ``seed``, disjoint from the checkpoint evaluations')."""
    from wmtrain.evaluate.protocol import ProtocolConfig, evaluate_run

    best = max(ckpt, key=lambda r: (r["success_E2"], r["success_E1"] + r["success_E2"] + r["success_E3"]))
    it = best["iteration"]
    tmp = work / "ckpt_eval" / f"{run_dir.name}_{it}"  # made by checkpoint_success: run.json + that checkpoint
    recs = evaluate_run(tmp, "sit", ProtocolConfig(trials=trials, num_envs=trials, seed=seed, record_trials=0),
                        experiment=f"it{it}")
    success = [float(np.mean([r.success for r in recs if r.condition_index == i])) for i in range(3)]
    print(f"  best checkpoint {it}, {trials} fresh trials per chair: success {[round(x, 2) for x in success]}")
    return {"iteration": it, "trials": trials, "seed": seed, "success": success}


def fall_steps(eval_dir: Path) -> dict[str, dict[str, list[int]]]:
    """experiment → condition → the control step of each fall in the final evaluation (from trials.parquet)."""
    import pyarrow.parquet as pq

    t = pq.read_table(eval_dir / "trials.parquet").to_pylist()
    out: dict[str, dict[str, list[int]]] = {}
    for r in t:
        if r["fell"]:
            out.setdefault(r["experiment"], {}).setdefault(r["condition"], []).append(int(r["steps"]))
    return out


def plot(path: Path, runs: dict[str, Path], ckpt: list[dict], falls: dict, clip_steps: int, num_envs: int) -> None:
    """The learning-curve figure (see the module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 3, figsize=(15, 8))
    tags = (
        ("Training/mean_reward", "mean return (training episodes)"),
        ("Training/mean_episode_length", "mean episode length (steps)"),
        ("Episode/terminated_frac", "falls per env step (training, 10-iteration mean)"),
    )
    for (tag, title), a in zip(tags, ax[0], strict=True):
        for name, rd in runs.items():
            sc = scalars(rd)
            if tag in sc:
                it, v = sc[tag]
                if tag.startswith("Episode"):
                    v = np.convolve(v, np.ones(10) / 10, mode="same")
                a.plot((it + 1) * STEPS_PER_ITERATION * num_envs / 1e6, v, label=name)
        a.set_title(title)
        a.set_xlabel("env steps (millions)")
        a.legend(fontsize=8)
    sc = scalars(runs["baseline"])
    a = ax[1, 0]
    if "Curriculum/assist_scale" in sc:
        it, v = sc["Curriculum/assist_scale"]
        a.plot((it + 1) * STEPS_PER_ITERATION * num_envs / 1e6, v, label="assist scale s(p)")
    if "Episode/mean_phase" in sc:
        it, v = sc["Episode/mean_phase"]
        a.plot((it + 1) * STEPS_PER_ITERATION * num_envs / 1e6, v, label="mean clip phase of running episodes")
    a.set_title("baseline curricula")
    a.set_xlabel("env steps (millions)")
    a.legend(fontsize=8)
    a = ax[1, 1]
    if ckpt:
        x = np.array([r["env_steps"] for r in ckpt]) * num_envs / 1e6
        for i, lab in enumerate(("0.20 m", "0.25 m", "0.30 m")):
            a.plot(x, [r[f"success_E{i + 1}"] for r in ckpt], "o-", label=f"success, chair {lab}")
        a2 = a.twinx()
        a2.plot(x, [r["steps_E2"] / clip_steps for r in ckpt], "k--", label="survived fraction of clip (0.25 m)")
        a2.set_ylim(0, 1.05)
        a2.legend(fontsize=8, loc="lower right")
    a.set_ylim(-0.02, 1.02)
    a.set_title("baseline checkpoints: evaluation without assistance, DR on")
    a.set_xlabel("env steps (millions)")
    a.legend(fontsize=8, loc="upper left")
    a = ax[1, 2]
    for name, conds in falls.items():
        steps = [s for v in conds.values() for s in v]
        if steps:
            a.hist(
                np.array(steps) * 0.02,
                bins=np.linspace(0, clip_steps * 0.02, 31),
                alpha=0.5,
                label=f"{name} ({len(steps)} falls)",
            )
    a.set_title("where the falls happen (final evaluation, all chairs)")
    a.set_xlabel("time into the clip (s)")
    a.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def slope_note(ckpt: list[dict], clip_steps: int, num_envs: int) -> str:
    """Samples needed at the measured slope: survival (0.25 m chair) against env steps, extrapolated to the
    clip's end."""
    if len(ckpt) < 2:
        return "too few checkpoints for a slope"
    x = np.array([r["env_steps"] for r in ckpt], dtype=float) * num_envs
    y = np.array([r["steps_E2"] for r in ckpt], dtype=float)
    k, c = np.polyfit(x, y, 1)
    s = np.array([r["success_E2"] for r in ckpt])
    note = (
        f"survival on the 0.25 m chair: {y[0]:.0f} → {y[-1]:.0f} control steps of {clip_steps} "
        f"over {x[-1] / 1e6:.2f} M env steps; "
        f"linear slope {k * 1e6:.1f} steps per million env steps"
    )
    if k > 0 and y[-1] < clip_steps:
        need = (clip_steps - (k * x[-1] + c)) / k
        note += f"; at that slope the whole clip is survived after ≈{(x[-1] + need) / 1e6:.1f} M env steps"
    note += f"; success {s[0]:.2f} → {s[-1]:.2f}"
    return note


def tables_md(
    eval_dir: Path, clock: Clock, iters: dict, commands: list[str], slope: str, ckpt: list[dict], minutes: float
) -> str:
    import pyarrow.parquet as pq

    t = pq.read_table(eval_dir / "trials.parquet").to_pylist()
    lines = [
        (eval_dir / "tables.md").read_text().strip(),
        "",
        "## Per condition (mean over trials)",
        "",
        "| experiment | condition | success | falls | mean steps | E_mpjpe (m) | E_mpjae (rad) | E_root_p (m) "
        "| E_root_r (rad) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for exp in dict.fromkeys(r["experiment"] for r in t):
        for cond in dict.fromkeys(r["condition"] for r in t):
            rows = [r for r in t if r["experiment"] == exp and r["condition"] == cond]

            def m(k, rows=rows):
                return float(np.mean([r[k] for r in rows]))

            lines.append(
                f"| {exp} | {cond} | {m('success'):.2f} | {m('fell'):.2f} | {m('steps'):.0f} | {m('E_mpjpe'):.4f} | "
                f"{m('E_mpjae'):.4f} | {m('E_root_p'):.4f} | {m('E_root_r'):.4f} |"
            )
    lines += [
        "",
        "## Baseline checkpoints (evaluation without assistance)",
        "",
        "| iteration | env steps (per env) | success 0.20 / 0.25 / 0.30 m | mean survived steps |",
        "|---|---|---|---|",
    ]
    for r in ckpt:
        lines.append(
            f"| {r['iteration']} | {r['env_steps']} | "
            f"{r['success_E1']:.2f} / {r['success_E2']:.2f} / {r['success_E3']:.2f} | "
            f"{r['steps_E1']:.0f} / {r['steps_E2']:.0f} / {r['steps_E3']:.0f} |"
        )
    lines += [
        "",
        f"Slope: {slope}.",
        "",
        f"## Wall time (budget {minutes:.0f} min)",
        "",
        "| step | iterations | wall (s) |",
        "|---|---|---|",
    ]
    lines += [f"| {k} | {iters.get(k, '')} | {v:.0f} |" for k, v in clock.steps.items()]
    lines += [f"| total | | {time.time() - clock.t0:.0f} |", "", "## Commands", "", "```"] + commands + ["```", ""]
    return "\n".join(lines)


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="wall-clock budget of the whole recipe")
    ap.add_argument("--work", type=Path, default=Path("runs/train_bench"))
    ap.add_argument(
        "--labels", type=Path, default=None, help="labels with the demo sit clips (default: wmlabel demo into WORK)"
    )
    ap.add_argument("--clips", nargs="+", default=list(CLIPS))
    ap.add_argument("--num-envs", type=int, default=256, help="environments per PPO iteration (64 drifted, see "
                    "docs/results.md)")
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--checkpoint-trials", type=int, default=10)
    ap.add_argument("--checkpoints", type=int, default=6, help="baseline checkpoints to evaluate along the run")
    ap.add_argument("--wm-epochs", type=int, default=15)
    ap.add_argument("--ankle-feedback", type=float, default=2.5, help="wmtrain ppo --ankle-feedback (0: off)")
    ap.add_argument("--shares", type=float, nargs=3, default=(0.65, 0.17, 0.18), help="stage 1, WM w/o ft, fine-tuning")
    ap.add_argument(
        "--threads", type=int, default=2, help="torch threads (PyTorch and MuJoCo's rollout pool share the cores)"
    )
    ap.add_argument("--docs", type=Path, default=None)
    return ap.parse_args()


def run_steps(a, clock: Clock, work: Path, commands: list[str]) -> tuple[Path, dict, float]:
    """Every training and evaluation command of the recipe, sized to the budget → (labels, iterations, s/iteration)."""
    env = {**os.environ, "OMP_NUM_THREADS": str(a.threads), "MPLBACKEND": "Agg"}
    bindir = Path(sys.executable).parent
    wmtrain, wmlabel = [str(bindir / "wmtrain")], [str(bindir / "wmlabel")]

    def shown(c) -> str:
        """An argument as the report shows it: paths under the work or labels folder as WORK/... or LABELS/..."""
        for root, name in ((work, "WORK"), (a.labels, "LABELS")):
            if root is not None and isinstance(c, Path) and c.is_absolute() and c.is_relative_to(root.resolve()):
                return str(Path(name) / c.relative_to(root.resolve()))
        return str(c)

    def run(name, cmd):
        commands.append(" ".join(Path(c).name if i == 0 else shown(c) for i, c in enumerate(cmd)))
        clock.run(name, [str(c) for c in cmd], env)

    labels = a.labels
    if labels is None:
        labels = work / "demo" / "labels"
        if not labels.is_dir():
            run("demo labels", wmlabel + ["demo", "--out", work / "demo"])
    run("WM fit", wmtrain + ["fit", labels, "--out", work / "wm", "--epochs", a.wm_epochs, "--restart"])
    wm = work / "wm" / "best.pt"

    # The calibration times the first iterations, when episodes are short and resets frequent; with longer
    # episodes later iterations took 1.37x as long (1.97 -> 2.7 s with 256 environments), so plan with that.
    per_it = CALIBRATION_MARGIN * seconds_per_iteration(labels, a.clips, a.num_envs, work, a.threads,
                                                        a.ankle_feedback)
    fixed_s = 240.0 + 0.25 * a.trials * 3 * 5  # evaluations (3 runs + 2 more of the baseline, 3 chairs each)
    train_s = max(clock.left_s() - fixed_s, 60.0)
    iters = {
        k: max(5, int(train_s * s / per_it))
        for k, s in zip(("stage 1", "WM w/o ft", "fine-tune"), a.shares, strict=True)
    }
    print(
        f"calibration: {per_it:.2f} s per iteration of {a.num_envs} envs; "
        f"{train_s / 60:.1f} min for training → {iters}",
        flush=True,
    )
    clip_args = [x for c in a.clips for x in ("--clip", c)]
    common = [labels, *clip_args, "--num-envs", a.num_envs, "--aids", "--residual", "--gains", "asap",
              "--ankle-feedback", a.ankle_feedback, "--no-pushes"]
    save = max(1, iters["stage 1"] // a.checkpoints)
    for d in ("baseline", "wm_no_ft", "wm_ft", "eval", "ckpt_eval"):
        shutil.rmtree(work / d, ignore_errors=True)
    out = {k: work / k for k in ("baseline", "wm_no_ft", "wm_ft", "eval")}
    stage1 = ["ppo", *common, "--out", out["baseline"], "--iterations", iters["stage 1"], "--save-interval", save]
    run("stage 1", wmtrain + stage1)
    n2 = iters["WM w/o ft"]
    run(
        "WM w/o ft",
        wmtrain + ["ppo", *common, "--out", out["wm_no_ft"], "--iterations", n2, "--wm", wm, "--save-interval", n2],
    )
    n3 = iters["fine-tune"]
    run("fine-tune", wmtrain + ["finetune", out["baseline"], "--wm", wm, "--out", out["wm_ft"], "--iterations", n3])
    compare = ["--compare", out["wm_no_ft"], "--compare", out["wm_ft"]]
    run(
        "eval",
        wmtrain
        + [
            "eval",
            out["baseline"],
            *compare,
            "--task",
            "sit",
            "--trials",
            a.trials,
            "--out",
            out["eval"],
            "--record",
            0,
        ],
    )
    # Two more readings of the baseline: with the training pushes on top of the paper's randomisation, and the
    # nominal robot (no randomisation, no pushes).
    for name, extra in (("eval_pushes", ["--pushes"]), ("eval_nominal", ["--no-randomization"])):
        shutil.rmtree(work / name, ignore_errors=True)
        run(name, wmtrain + ["eval", out["baseline"], "--task", "sit", "--trials", a.trials, "--out", work / name,
                             "--record", 0, *extra])
    return labels, iters, per_it


def extra_readings(work: Path) -> dict[str, list[float]]:
    """Baseline success per chair of the extra evaluations (name → [E1, E2, E3])."""
    import pyarrow.parquet as pq

    out = {}
    for name in ("eval_pushes", "eval_nominal"):
        f = work / name / "trials.parquet"
        if f.is_file():
            t = pq.read_table(f).to_pylist()
            out[name] = [float(np.mean([r["success"] for r in t if r["condition_index"] == i])) for i in range(3)]
    return out


def write_report(a, clock: Clock, work: Path, commands: list[str], labels: Path, iters: dict, per_it: float) -> None:
    """Checkpoint evaluations, the figure, the tables and recipe.json (copied to --docs)."""
    t = time.time()
    ckpt = checkpoint_success(work / "baseline", a.checkpoint_trials, work)
    best = best_checkpoint_reading(work / "baseline", ckpt, a.trials, work)
    clock.steps["checkpoint evaluations"] = time.time() - t

    from wmlabel.robots import get_profile
    from wmtrain.env.reference import load_reference

    clip_steps = load_reference(labels, a.clips[0], get_profile("g1_23dof"), 0.02).num_steps
    falls = fall_steps(work / "eval")
    runs = {"baseline": work / "baseline", "WM w/o ft": work / "wm_no_ft", "WM+ft": work / "wm_ft"}
    plot(work / "curves.png", runs, ckpt, falls, clip_steps, a.num_envs)
    slope = slope_note(ckpt, clip_steps, a.num_envs)
    md = tables_md(work / "eval", clock, iters, commands, slope, ckpt, a.minutes)
    extra = extra_readings(work)
    labels_of = {"eval_pushes": "with the training pushes (`--pushes`)",
                 "eval_nominal": "nominal robot (`--no-randomization`)"}
    rows = [f"| baseline, {labels_of[k]} | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.2f} |" for k, v in extra.items()]
    b = best["success"]
    rows.append(f"| baseline checkpoint {best['iteration']} (best 0.25 m success at the checkpoint evaluations), "
                f"{best['trials']} fresh trials (seed {best['seed']}) | {b[0]:.2f} | {b[1]:.2f} | {b[2]:.2f} |")
    md = md.replace("## Per condition", "\n".join(
        ["## The baseline under other evaluation settings", "",
         "| evaluation | E1_succ (0.20 m) | E2_succ (0.25 m) | E3_succ (0.30 m) |", "|---|---|---|---|", *rows,
         "", "## Per condition"]), 1)
    (work / "tables.md").write_text(md)
    rec = {
        "budget_min": a.minutes,
        "wall_s": time.time() - clock.t0,
        "steps_s": clock.steps,
        "iterations": iters,
        "s_per_iteration": per_it,
        "num_envs": a.num_envs,
        "clips": a.clips,
        "checkpoints": ckpt,
        "baseline_other_evaluations": extra,
        "best_checkpoint": best,
        "slope": slope,
        "commands": commands,
        "load_average_1min": os.getloadavg()[0],
    }
    (work / "recipe.json").write_text(json.dumps(rec, indent=2))
    if a.docs is not None:
        (a.docs / "images").mkdir(parents=True, exist_ok=True)
        shutil.copy(work / "curves.png", a.docs / "images" / "train_curves.png")
        (a.docs / "train_tables.md").write_text(md)
    print("\n" + md)
    print(f"recipe wall {time.time() - clock.t0:.0f} s of a {a.minutes * 60:.0f} s budget → {work}")


def main() -> None:
    a = parse_args()
    clock = Clock(a.minutes)
    work = a.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    commands: list[str] = []
    labels, iters, per_it = run_steps(a, clock, work, commands)
    write_report(a, clock, work, commands, labels, iters, per_it)


if __name__ == "__main__":
    main()
