"""The paper's experiment for one task on one CPU machine, within a wall-clock budget: WM fit, stage 1 (baseline)
on ONE reference clip, WM w/o ft with as many iterations as stage 1 + fine-tuning, stage 2 (WM fine-tuning), the
paper's evaluation on the task's three conditions with that same reference, ablation rows, a sim-to-sim row,
learning curves, the WM gate against the labels over an evaluation episode, and both tables.

    python bench/train.py --task sit|lie|lean-shoulder|lean-elbow [--minutes 60] [--work runs/train_bench]
                          [--labels DIR] [--reference CLIP] [--ablations residual ankle box] [--library] [--docs docs]

Every step is the ``wmtrain`` command a user would type (printed before it runs); for ``--task sit``:

    wmlabel demo --out WORK/demo                                   (only without --labels)
    wmtrain fit LABELS --out WORK/wm --epochs E &                  (in the background, beside stage 1)
    wmtrain ppo LABELS --clip demo_sit_025cm --num-envs 256 --out WORK/baseline --iterations N1 \
        --aids --residual --gains asap --ankle-feedback 2.5 --no-pushes        (wmtrain ppo's defaults)
    wmtrain ppo ... --out WORK/wm_no_ft --iterations N1+N2 --wm WORK/wm/best.pt
    wmtrain finetune WORK/baseline --wm WORK/wm/best.pt --out WORK/wm_ft --iterations N2
    wmtrain eval WORK/baseline --compare WORK/wm_no_ft --compare WORK/wm_ft --task sit --trials 50 --out WORK/eval
    wmtrain ppo ... (one deviation taken out) --out WORK/ablation_<name> --iterations N1       (per --ablations)
    wmtrain eval WORK/baseline --compare WORK/ablation_* --task sit --trials 50 --out WORK/eval_ablations
    wmtrain eval WORK/baseline --compare WORK/wm_no_ft --compare WORK/wm_ft --task sit --sim2sim --out WORK/eval_sim2sim
    wmtrain ppo LABELS --clip (the task's 3 clips) ... --out WORK/library; wmtrain eval ... --conditions library
                                                                                              (only with --library)

The reference (``--reference``, default the task's middle condition: ``demo_sit_025cm``, ``demo_lie_45deg``,
``demo_lean_elbow_20cm``, ``demo_lean_shoulder_20cm``) is the one clip stage 1 learns and every condition meets.
Iterations come from the budget: a short calibration measures seconds per PPO iteration on this machine now, and
N1 is solved so that stage 1, WM w/o ft (N1 + N2, gated: ``WM_COST`` × per iteration), fine-tuning (N2 = ``--ft-ratio``
× N1; the paper's 2000 / 5000) and the ablations (N1 each) fit what is left after the fixed steps (``--iterations
N1`` skips the calibration). The box-feet ablation trains on the MJCF's capsule feet: ``wmtrain ppo`` has no
option for it, so it runs the same training through the library (``bench/train.py --capsule-stage1 ...``, printed).
Writes WORK/curves.png, WORK/gate.png (+ gate.json), WORK/tables.md and WORK/recipe.json; with ``--docs DIR`` copies
them to DIR/images/train_curves_<task>.png, DIR/images/gate_<task>.png and DIR/train_tables_<task>.md.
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

REFERENCES = {"sit": "demo_sit_025cm", "lie": "demo_lie_45deg", "lean-elbow": "demo_lean_elbow_20cm",
              "lean-shoulder": "demo_lean_shoulder_20cm"}
LIBRARIES = {"sit": ("demo_sit_025cm", "demo_sit_020cm", "demo_sit_030cm"),
             "lie": ("demo_lie_45deg", "demo_lie_00deg", "demo_lie_90deg"),
             "lean-elbow": ("demo_lean_elbow_20cm", "demo_lean_elbow_10cm", "demo_lean_elbow_30cm"),
             "lean-shoulder": ("demo_lean_shoulder_20cm", "demo_lean_shoulder_10cm", "demo_lean_shoulder_30cm")}
ABLATIONS = {"residual": "without residual actions (`--residual` off)",
             "ankle": "without the ankle law (`--ankle-feedback 0`)",
             "box": "capsule feet instead of box feet (trained and evaluated on capsules)"}
ANKLE_LAW = 2.5  # rad per unit tilt error: the ankle ablation's law when the recipe has none
STEPS_PER_ITERATION = 24  # PPOConfig.num_steps_per_env
CALIBRATION_MARGIN = 1.35  # planned / calibrated seconds per iteration (see run_steps)
WM_COST = 1.6  # seconds per iteration with the WM gate / without (docs/finetune.md: 3525 → 2255 env steps/s)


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

    def start(self, name: str, cmd: list[str], env: dict, log: Path) -> tuple[str, subprocess.Popen, float, Path]:
        """``cmd`` in the background, its output to ``log``; :meth:`wait` for it."""
        print(f"\n$ {' '.join(cmd)} > {log.name} &", flush=True)
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "w") as f:
            proc = subprocess.Popen(cmd, env=env, stdout=f, stderr=subprocess.STDOUT)
        return name, proc, time.time(), log

    def wait(self, job: tuple[str, subprocess.Popen, float, Path]) -> None:
        name, proc, t, log = job
        if proc.wait() != 0:
            raise subprocess.CalledProcessError(proc.returncode, proc.args, output=log.read_text()[-2000:])
        self.steps[name] = time.time() - t
        print(f"[{name} (in the background, {log.name}): {self.steps[name]:.0f} s; {self.left_s() / 60:.1f} min of "
              "the budget left]", flush=True)


def stage1_env_config(iterations: int, residual: bool, ankle_feedback: float, foot_geoms: str = "box"):
    """The EnvConfig ``wmtrain ppo --aids [--residual] --gains asap --ankle-feedback K --no-pushes`` builds, with the
    feet's collision geometry ``foot_geoms`` (the CLI has no option for it: the default is box)."""
    import dataclasses

    from wmtrain.env.config import EnvConfig, PushConfig
    from wmtrain.ppo import PPOConfig

    cfg = EnvConfig(gains="asap", residual_actions=residual, ankle_tilt_feedback=ankle_feedback,
                    pushes=PushConfig(enabled=False))
    cfg = dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, foot_geoms=foot_geoms))
    return cfg.with_training_aids(iterations * PPOConfig().num_steps_per_env)


def seconds_per_iteration(labels: Path, clip: str, num_envs: int, work: Path, ankle_feedback: float) -> float:
    """Seconds per PPO iteration (collection + update) of stage 1 on this machine now: 3 iterations timed after a
    first one."""
    import contextlib
    import io

    import torch

    from wmtrain.ppo import PPOConfig, make_env, make_runner

    callers = torch.get_num_threads()
    torch.set_num_threads(1)  # as wmtrain ppo collects; the update chooses its own (PPOConfig.update_threads)
    env = make_env(labels, clip, stage1_env_config(1000, True, ankle_feedback), num_envs, "cpu", 0)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = make_runner(env, PPOConfig(save_interval=10**6), work / "calibration", "cpu")
        runner.learn(1)
        t = time.time()
        runner.learn(3)
    env.close()
    torch.set_num_threads(callers)
    shutil.rmtree(work / "calibration", ignore_errors=True)
    return (time.time() - t) / 3


def capsule_stage1(labels: str, clip: str, out: str, iterations: int, num_envs: int, ankle_feedback: float,
                   save_interval: int) -> None:
    """Stage 1 as ``wmtrain ppo`` trains it, on the MJCF's capsule feet (the box-feet ablation)."""
    from wmtrain.ppo import PPOConfig, train

    res = train(labels, clip, out, num_envs=num_envs, iterations=iterations, device="cpu", seed=0,
                env_cfg=stage1_env_config(iterations, True, ankle_feedback, "capsules"),
                ppo_cfg=PPOConfig(save_interval=save_interval))
    print(f"trained {res.iterations} iterations on capsule feet → {res.run_dir}")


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


def condition_labels(task: str) -> list[str]:
    from wmtrain.evaluate.conditions import conditions

    return [c.label for c in conditions(task)]


def checkpoint_success(run_dir: Path, task: str, trials: int, work: Path, seed: int = 0) -> list[dict]:
    """Success per condition of every checkpoint of a run (evaluation seeds from ``seed``): each checkpoint alone in a
    scratch run directory under ``work``."""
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
            tmp, task, ProtocolConfig(trials=trials, num_envs=trials, seed=seed, record_trials=0), experiment=f"it{it}"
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


def fall_steps(eval_dir: Path) -> dict[str, dict[str, list[int]]]:
    """experiment → condition → the control step of each fall in the final evaluation (from trials.parquet)."""
    import pyarrow.parquet as pq

    t = pq.read_table(eval_dir / "trials.parquet").to_pylist()
    out: dict[str, dict[str, list[int]]] = {}
    for r in t:
        if r["fell"]:
            out.setdefault(r["experiment"], {}).setdefault(r["condition"], []).append(int(r["steps"]))
    return out


def plot(path: Path, task: str, runs: dict[str, Path], ckpt: list[dict], falls: dict, clip_steps: int,
         num_envs: int) -> None:
    """The learning-curve figure: return, episode length, falls of the training episodes; the baseline's curricula,
    its checkpoints' success, when the final trials fell."""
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
                if tag.startswith("Episode") and len(v) >= 10:
                    v = np.convolve(v, np.ones(10) / 10, mode="same")
                a.plot((it + 1) * STEPS_PER_ITERATION * num_envs / 1e6, v, label=name)
        a.set_title(title)
        a.set_xlabel("env steps (millions)")
        a.legend(fontsize=7)
    sc = scalars(runs["baseline"])
    a = ax[1, 0]
    for tag, lab in (("Curriculum/assist_scale", "assist scale s(p)"),
                     ("Episode/mean_phase", "mean clip phase of running episodes")):
        if tag in sc:
            it, v = sc[tag]
            a.plot((it + 1) * STEPS_PER_ITERATION * num_envs / 1e6, v, label=lab)
    a.set_title("baseline curricula")
    a.set_xlabel("env steps (millions)")
    a.legend(fontsize=8)
    a = ax[1, 1]
    if ckpt:
        x = np.array([r["env_steps"] for r in ckpt]) * num_envs / 1e6
        for i, lab in enumerate(condition_labels(task)):
            a.plot(x, [r[f"success_E{i + 1}"] for r in ckpt], "o-", label=f"success, {lab}")
        a2 = a.twinx()
        a2.plot(x, [r["steps_E2"] / clip_steps for r in ckpt], "k--", label="survived fraction of clip (E2)")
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
            a.hist(np.array(steps) * 0.02, bins=np.linspace(0, clip_steps * 0.02, 31), alpha=0.5,
                   label=f"{name} ({len(steps)} falls)")
    a.set_title("where the falls happen (final evaluation, all conditions)")
    a.set_xlabel("time into the clip (s)")
    a.legend(fontsize=8)
    fig.suptitle(f"{task}: one reference clip")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def success_rows(eval_dir: Path) -> dict[str, list[float]]:
    """experiment → success per condition [E1, E2, E3] of an evaluation directory."""
    import pyarrow.parquet as pq

    f = eval_dir / "trials.parquet"
    if not f.is_file():
        return {}
    t = pq.read_table(f).to_pylist()
    return {e: [float(np.mean([r["success"] for r in t if r["experiment"] == e and r["condition_index"] == i]))
                for i in range(3)] for e in dict.fromkeys(r["experiment"] for r in t)}


def per_condition_lines(eval_dir: Path) -> list[str]:
    import pyarrow.parquet as pq

    t = pq.read_table(eval_dir / "trials.parquet").to_pylist()
    lines = [
        "| experiment | condition | success | falls | mean steps | E_mpjpe (m) | E_mpjae (rad) | E_mpjve (rad/s) "
        "| E_root_p (m) | E_root_r (rad) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for exp in dict.fromkeys(r["experiment"] for r in t):
        for cond in dict.fromkeys(r["condition"] for r in t):
            rows = [r for r in t if r["experiment"] == exp and r["condition"] == cond]

            def m(k, rows=rows):
                return float(np.mean([r[k] for r in rows]))

            lines.append(
                f"| {exp} | {cond} | {m('success'):.2f} | {m('fell'):.2f} | {m('steps'):.0f} | {m('E_mpjpe'):.4f} | "
                f"{m('E_mpjae'):.4f} | {m('E_mpjve'):.4f} | {m('E_root_p'):.4f} | {m('E_root_r'):.4f} |"
            )
    return lines


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def _rate_table(title: str, rows: dict[str, list[float]], labels: list[str], names: dict | None = None) -> list[str]:
    if not rows:
        return []
    out = ["", f"## {title}", "", "| experiment | " + " | ".join(f"E{i + 1}_succ ({lab})" for i, lab in
                                                                 enumerate(labels)) + " |", "|---|---|---|---|"]
    for e, v in rows.items():
        out.append(f"| {(names or {}).get(e, e)} | {v[0]:.2f} | {v[1]:.2f} | {v[2]:.2f} |")
    return out


def tables_md(a, work: Path, clock: Clock, iters: dict, commands: list[str], ckpt: list[dict], gate: dict | None,
              ablation_names: dict) -> str:
    labels = condition_labels(a.task)
    lines = [f"# {a.task}: the paper's tables (one reference: `{a.reference}`)", "",
             (work / "eval" / "tables.md").read_text().strip()]
    lines += _rate_table("Ablations: the baseline with each of the project's controller deviations taken out "
                         "(same stage-1 iterations)", success_rows(work / "eval_ablations"), labels, ablation_names)
    s2s = {f"{k}, sim-to-sim (capsule feet, MuJoCo default solver)": v
           for k, v in success_rows(work / "eval_sim2sim").items()}
    lines += _rate_table("Sim-to-sim: the final policies on a model they were not trained on", s2s, labels)
    lib = {f"{k} — motion library of 3 clips, each condition on its own clip (matched, not the paper's test)": v
           for k, v in success_rows(work / "eval_library").items()}
    lines += _rate_table("Motion library (separate reading)", lib, labels)
    lines += ["", "## Per condition (mean over trials)", "", *per_condition_lines(work / "eval")]
    lines += ["", "## Baseline checkpoints (evaluation without assistance)", "",
              f"| iteration | env steps (per env) | success {' / '.join(labels)} | mean survived steps |",
              "|---|---|---|---|"]
    for r in ckpt:
        lines.append(f"| {r['iteration']} | {r['env_steps']} | {r['success_E1']:.2f} / {r['success_E2']:.2f} / "
                     f"{r['success_E3']:.2f} | {r['steps_E1']:.0f} / {r['steps_E2']:.0f} / {r['steps_E3']:.0f} |")
    if gate is not None:
        dt = 0.02

        def sec(k):
            return "never" if gate[k] is None else f"{gate[k] * dt:.2f} s"

        lines += ["", "## The WM gate over one evaluation episode (WM+ft, E2, seed 0; gate.png)", "",
                  f"Joints the labels relax: {', '.join(gate['relaxed_joints']) or 'none'}. Mean w_t over them < 0.5 "
                  f"from {sec('gate_open_step')} on the robot's own states ({sec('wm_on_reference_open_step')} when "
                  f"the WM is fed the reference's trajectory); labels from {sec('label_open_step')}; support reached "
                  f"at {sec('support_contact_step')}; episode {gate['steps'] * dt:.2f} s "
                  f"({'fell' if gate['fell'] else 'to the clip end'}), success {gate['success']}. Mean |w_t − label| "
                  f"{gate['mean_abs_w_minus_label']:.3f} (robot states), {gate['mean_abs_w_ref_minus_label']:.3f} "
                  f"(reference states). All joints' w_t in the first 0.2 s: min {gate['w_min_first_0_2s']:.2f}, "
                  f"mean {gate['w_mean_first_0_2s']:.2f}; after it, while the labels say active: mean "
                  f"{_fmt(gate['w_mean_while_labels_active'])}."]
    lines += ["", f"## Wall time (budget {a.minutes:.0f} min)", "", "| step | iterations | wall (s) |", "|---|---|---|"]
    lines += [f"| {k} | {iters.get(k, '')} | {v:.0f} |" for k, v in clock.steps.items()]
    lines += [f"| recipe (the WM fit overlaps stage 1) | | {time.time() - clock.t0:.0f} |", "", "## Commands", "",
              "```"]
    lines += commands + ["```", ""]
    return "\n".join(lines)


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="sit", choices=sorted(REFERENCES))
    ap.add_argument("--minutes", type=float, default=60.0, help="wall-clock budget of the whole recipe")
    ap.add_argument("--work", type=Path, default=None, help="default runs/train_bench/TASK")
    ap.add_argument("--labels", type=Path, default=None, help="labels with the demo clips (default: wmlabel demo)")
    ap.add_argument("--reference", default=None, help="the ONE stage-1 clip (default: the task's middle condition)")
    ap.add_argument("--num-envs", type=int, default=256, help="environments per PPO iteration (docs/results.md)")
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--checkpoint-trials", type=int, default=10)
    ap.add_argument("--checkpoints", type=int, default=6, help="baseline checkpoints to evaluate along the run")
    ap.add_argument("--wm-epochs", type=int, default=15)
    ap.add_argument("--ankle-feedback", type=float, default=2.5, help="wmtrain ppo --ankle-feedback of the "
                    "recipe (2.5, wmtrain ppo's default; the 'ankle' ablation turns it off, or on at 2.5 when it is 0)")
    ap.add_argument("--ft-ratio", type=float, default=0.4, help="fine-tuning / stage-1 iterations (paper 2000/5000)")
    ap.add_argument("--iterations", type=int, default=None, help="stage-1 iterations N1 (skips the calibration)")
    ap.add_argument("--ablations", nargs="*", default=list(ABLATIONS), choices=list(ABLATIONS))
    ap.add_argument("--library", action="store_true", help="also train and report the 3-clip motion library")
    ap.add_argument("--no-sim2sim", action="store_true", help="skip the sim-to-sim evaluation")
    ap.add_argument("--threads", type=int, default=2, help="torch threads")
    ap.add_argument("--docs", type=Path, default=None)
    ap.add_argument("--report-only", action="store_true", help="only the report of a finished WORK (plan.json)")
    a = ap.parse_args(argv)
    a.reference = a.reference or REFERENCES[a.task]
    a.work = a.work or Path("runs/train_bench") / a.task
    return a


def plan(a, clock: Clock, labels: Path, work: Path) -> tuple[dict, float]:
    """Iterations per training from the budget (or ``--iterations``) → ({step: iterations}, s per iteration)."""
    per_it = float("nan")
    n_abl = len(a.ablations) + (1 if a.library else 0)
    if a.iterations is None:
        # The calibration times the first iterations, when episodes are short; later iterations took 1.37x as long.
        per_it = CALIBRATION_MARGIN * seconds_per_iteration(labels, a.reference, a.num_envs, work, a.ankle_feedback)
        evals = 4 + n_abl + (0 if a.no_sim2sim else 3)  # runs evaluated on 3 conditions each
        fixed_s = 180.0 + 0.3 * a.trials * 3 * evals
        train_s = max(clock.left_s() - fixed_s, 60.0)
        # stage 1 + WM w/o ft (N1 + N2, gated) + fine-tune (N2, gated) + ablations (N1 each) = train_s
        units = 1.0 + WM_COST * (1.0 + 2.0 * a.ft_ratio) + n_abl
        n1 = max(5, int(train_s / per_it / units))
        print(f"calibration: {per_it:.2f} s per iteration of {a.num_envs} envs (x{WM_COST} with the WM gate); "
              f"{train_s / 60:.1f} min for training", flush=True)
    else:
        n1 = a.iterations
    n2 = max(1, int(round(a.ft_ratio * n1)))
    iters = {"stage 1": n1, "WM w/o ft": n1 + n2, "fine-tune": n2}
    iters.update({f"ablation {k}": n1 for k in a.ablations})
    if a.library:
        iters["library"] = n1
    print(f"iterations: {iters}", flush=True)
    return iters, per_it


def run_steps(a, clock: Clock, work: Path, commands: list[str]) -> tuple[Path, dict, float, dict]:
    """Every training and evaluation command of the recipe → (labels, iterations, s/iteration, ablation names)."""
    env = {**os.environ, "OMP_NUM_THREADS": str(a.threads), "MPLBACKEND": "Agg"}
    bindir = Path(sys.executable).parent
    wmtrain, wmlabel = [str(bindir / "wmtrain")], [str(bindir / "wmlabel")]

    def shown(c) -> str:
        """An argument as the report shows it: paths under the work or labels folder as WORK/... or LABELS/..."""
        for root, name in ((work, "WORK"), (a.labels, "LABELS")):
            if root is not None and isinstance(c, Path) and c.is_absolute() and c.is_relative_to(root.resolve()):
                return str(Path(name) / c.relative_to(root.resolve()))
        return str(c)

    def as_shown(cmd) -> str:
        return " ".join(Path(c).name if i == 0 else shown(c) for i, c in enumerate(cmd))

    def run(name, cmd):
        commands.append(as_shown(cmd))
        clock.run(name, [str(c) for c in cmd], env)

    def start(name, cmd, log):
        commands.append(as_shown(cmd) + " &")
        return clock.start(name, [str(c) for c in cmd], env, log)

    labels = a.labels
    if labels is None:
        labels = work / "demo" / "labels"
        if not labels.is_dir():
            run("demo labels", wmlabel + ["demo", "--out", work / "demo"])
    iters, per_it = plan(a, clock, labels, work)  # calibrated on the idle machine, before the WM fit starts
    # The WM fit (one CPU thread) runs beside stage 1, which does not need it.
    wm_job = start("WM fit", wmtrain + ["fit", labels, "--out", work / "wm", "--epochs", a.wm_epochs, "--restart"],
                   work / "wm_fit.log")
    wm = work / "wm" / "best.pt"
    n1, n2 = iters["stage 1"], iters["fine-tune"]
    flags = ["--num-envs", a.num_envs, "--aids", "--gains", "asap", "--no-pushes"]
    common = [labels, "--clip", a.reference, *flags, "--residual", "--ankle-feedback", a.ankle_feedback]
    save = max(1, n1 // a.checkpoints)
    for d in ("baseline", "wm_no_ft", "wm_ft", "eval", "eval_ablations", "eval_sim2sim", "library", "eval_library",
              "ckpt_eval", *(f"ablation_{k}" for k in ABLATIONS)):
        shutil.rmtree(work / d, ignore_errors=True)
    out = {k: work / k for k in ("baseline", "wm_no_ft", "wm_ft")}
    run("stage 1", wmtrain + ["ppo", *common, "--out", out["baseline"], "--iterations", n1, "--save-interval", save])
    clock.wait(wm_job)
    nw = iters["WM w/o ft"]
    run("WM w/o ft", wmtrain + ["ppo", *common, "--out", out["wm_no_ft"], "--iterations", nw, "--wm", wm,
                                "--save-interval", nw])
    run("fine-tune", wmtrain + ["finetune", out["baseline"], "--wm", wm, "--out", out["wm_ft"], "--iterations", n2])
    ev = ["--task", a.task, "--trials", a.trials, "--record", 0]
    run("eval", wmtrain + ["eval", out["baseline"], "--compare", out["wm_no_ft"], "--compare", out["wm_ft"], *ev,
                           "--out", work / "eval"])
    ablation_names = {}
    for k in a.ablations:
        d = work / f"ablation_{k}"
        if k == "box":
            run(f"ablation {k}", [sys.executable, __file__, "--capsule-stage1", labels, a.reference, d, n1, a.num_envs,
                                  a.ankle_feedback, n1])
        else:
            abl = [labels, "--clip", a.reference, *flags]
            # wmtrain ppo's actions are residual by default: the residual ablation says --no-residual
            ankle_ablation = 0.0 if a.ankle_feedback else ANKLE_LAW
            abl += (["--no-residual", "--ankle-feedback", a.ankle_feedback] if k == "residual"
                    else ["--residual", "--ankle-feedback", ankle_ablation])
            run(f"ablation {k}", wmtrain + ["ppo", *abl, "--out", d, "--iterations", n1, "--save-interval", n1])
        name = f"with the ankle law (`--ankle-feedback {ANKLE_LAW}`)" if k == "ankle" and not a.ankle_feedback \
            else ABLATIONS[k]
        ablation_names[f"baseline ({d.name})"] = f"baseline {name}"
    if a.ablations:
        law = "ankle law" if a.ankle_feedback else "no ankle law"
        ablation_names["baseline (baseline)"] = f"baseline (residual actions, {law}, box feet: the recipe)"
        compare = [x for k in a.ablations for x in ("--compare", work / f"ablation_{k}")]
        run("eval ablations", wmtrain + ["eval", out["baseline"], *compare, *ev, "--out", work / "eval_ablations"])
    if not a.no_sim2sim:
        run("eval sim2sim", wmtrain + ["eval", out["baseline"], "--compare", out["wm_no_ft"], "--compare",
                                       out["wm_ft"], *ev, "--sim2sim", "--out", work / "eval_sim2sim"])
    if a.library:
        lib = [x for c in LIBRARIES[a.task] for x in ("--clip", c)]
        run("library", wmtrain + ["ppo", labels, *lib, *flags, "--residual", "--ankle-feedback", a.ankle_feedback,
                                  "--out", work / "library", "--iterations", n1, "--save-interval", n1])
        run("eval library", wmtrain + ["eval", work / "library", *ev, "--conditions", "library",
                                       "--out", work / "eval_library"])
    return labels, iters, per_it, ablation_names


def write_report(a, clock: Clock, work: Path, commands: list[str], labels: Path, iters: dict, per_it: float,
                 ablation_names: dict) -> None:
    """Checkpoint evaluations, the figures, the tables and recipe.json (copied to --docs)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from gate_trace import gate_trace, plot_gate, summary

    from wmlabel.robots import get_profile
    from wmtrain.env.reference import load_reference

    t = time.time()
    ckpt = checkpoint_success(work / "baseline", a.task, a.checkpoint_trials, work)
    clock.steps["checkpoint evaluations"] = time.time() - t
    t = time.time()
    trace = gate_trace(work / "wm_ft", a.task, condition=1, seed=0)
    plot_gate(work / "gate.png", trace)
    gate = summary(trace)
    (work / "gate.json").write_text(json.dumps(gate, indent=2, default=str))
    clock.steps["gate trace"] = time.time() - t
    clip_steps = load_reference(labels, a.reference, get_profile("g1_23dof"), 0.02).num_steps
    runs = {"baseline": work / "baseline", "WM w/o ft": work / "wm_no_ft", "WM+ft": work / "wm_ft"}
    plot(work / "curves.png", a.task, runs, ckpt, fall_steps(work / "eval"), clip_steps, a.num_envs)
    md = tables_md(a, work, clock, iters, commands, ckpt, gate, ablation_names)
    (work / "tables.md").write_text(md)
    rec = {"task": a.task, "reference": a.reference, "budget_min": a.minutes, "wall_s": time.time() - clock.t0,
           "steps_s": clock.steps, "iterations": iters, "s_per_iteration": per_it, "num_envs": a.num_envs,
           "trials": a.trials, "checkpoints": ckpt, "gate": gate, "commands": commands,
           "success": {k: success_rows(work / k) for k in ("eval", "eval_ablations", "eval_sim2sim", "eval_library")},
           "load_average_1min": os.getloadavg()[0]}
    (work / "recipe.json").write_text(json.dumps(rec, indent=2, default=str))
    if a.docs is not None:
        (a.docs / "images").mkdir(parents=True, exist_ok=True)
        shutil.copy(work / "curves.png", a.docs / "images" / f"train_curves_{a.task}.png")
        shutil.copy(work / "gate.png", a.docs / "images" / f"gate_{a.task}.png")
        (a.docs / f"train_tables_{a.task}.md").write_text(md)
    print("\n" + md)
    print(f"recipe wall {time.time() - clock.t0:.0f} s of a {a.minutes * 60:.0f} s budget → {work}")


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--capsule-stage1":  # the box-feet ablation's training step
        lab, clip, out, n, envs, ankle, save = sys.argv[2:9]
        capsule_stage1(lab, clip, out, int(n), int(envs), float(ankle), int(save))
        return
    a = parse_args()
    clock = Clock(a.minutes)
    work = a.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    commands: list[str] = []
    if a.report_only:
        saved = json.loads((work / "plan.json").read_text())
        labels, iters, per_it, names = Path(saved["labels"]), saved["iterations"], saved["s_per_iteration"], \
            saved["ablation_names"]
        commands, clock.steps = saved["commands"], saved["steps_s"]
    else:
        labels, iters, per_it, names = run_steps(a, clock, work, commands)
        plan_rec = {"labels": str(labels), "iterations": iters, "s_per_iteration": per_it, "ablation_names": names,
                    "commands": commands, "steps_s": clock.steps}
        (work / "plan.json").write_text(json.dumps(plan_rec, indent=2))
    write_report(a, clock, work, commands, labels, iters, per_it, names)


if __name__ == "__main__":
    main()
