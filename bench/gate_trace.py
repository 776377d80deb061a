"""The WM gate at work over one evaluation episode: w_t on the robot's own states against the reference's labels.

    python bench/gate_trace.py RUN_DIR --task sit [--condition 1] [--seed 0] [--png OUT.png]

RUN_DIR is a run with a WM (``wmtrain finetune`` or ``wmtrain ppo --wm``). One trial of the condition (index 0–2,
default the middle one) runs as ``wmtrain eval`` runs it (same overrides, randomisation on); the figure shows, per
joint and control step, the gate w_t the policy's torques got (computed by the WM from the robot's own joint
history), the WM's output when it is fed the reference's own joint trajectory instead, and the labels the WM was
trained to reproduce (``wm_target``), with the weightless interval, the supporting contact (pelvis on the chair,
torso on the bed, the support arm on the wall) and the pelvis height beside them. Printed: when the gate opens
(mean w over the joints the labels ever relax < 0.5) against when the labels open and when the support is reached.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

SUPPORT = {"sit": (("pelvis",), "chair"), "lie": (("torso_link",), "bed"),
           "lean-elbow": (("{side}_elbow_link",), "wall"),
           "lean-shoulder": (("{side}_shoulder_roll_link", "{side}_shoulder_yaw_link", "torso_link"), "wall")}


def _first(mask: np.ndarray) -> int | None:
    i = np.nonzero(mask)[0]
    return int(i[0]) if len(i) else None


def wm_on_reference(wm_checkpoint: str, ref, profile) -> np.ndarray:
    """(T, K) the WM's output when fed the reference's own joint positions as q_t (the states its labels describe)."""
    from wmtrain.wm_gate import WMGate, future_reference_frames

    gate = WMGate.from_checkpoint(wm_checkpoint, 1, joint_names=list(profile.joint_names), control_dt_s=ref.dt_s)
    wm, idx = gate.wm, gate.joint_index
    wm.reset()
    out = np.empty_like(ref.dof_pos_rad)
    for k in range(ref.num_steps):
        q_now = ref.dof_pos_rad[k][None]
        q_f = future_reference_frames(ref.dof_pos_rad, np.array([k]), wm.future_frames)
        if idx is not None:
            q_now, q_f = q_now[:, idx], q_f[:, :, idx]
        w = np.asarray(wm.step(q_now.astype(np.float32), q_f.astype(np.float32)), dtype=np.float64)[0]
        if idx is not None:
            full = np.empty_like(w)
            full[idx] = w
            w = full
        out[k] = np.clip(w, 0.0, 1.0)
    return out


def gate_trace(run_dir: str | Path, task: str, condition: int = 1, seed: int = 0, labels_dir=None) -> dict:
    """One evaluation trial of ``run_dir`` on condition ``condition`` of ``task`` → the traces (see the module)."""
    from wmlabel.motion import load_labels
    from wmlabel.robots import get_profile
    from wmtrain.env.config import EnvConfig
    from wmtrain.env.reference import find_labels_file, load_reference
    from wmtrain.evaluate.conditions import conditions
    from wmtrain.evaluate.protocol import (
        ProtocolConfig,
        _condition_overrides,
        condition_reference,
        free_leg_side,
        run_trials,
    )
    from wmtrain.evaluate.success import success
    from wmtrain.runs import load_run_policy, read_run

    saved = read_run(run_dir)
    if not saved.get("wm"):
        raise SystemExit(f"error: {run_dir}: not a run with a WM (kind {saved['kind']})")
    env_cfg = EnvConfig.from_dict(saved["env"])
    profile = get_profile(env_cfg.robot)
    labels_dir = labels_dir or saved["labels"]
    base = load_reference(labels_dir, saved["clip_id"], profile, env_cfg.control_dt_s)
    cond = conditions(task)[condition]
    ref = condition_reference(base, cond, None, profile)
    pcfg = ProtocolConfig(trials=1, num_envs=1, seed=seed)
    policy, env = load_run_policy(run_dir, reference=ref, num_envs=1, seed=seed,
                                  env_overrides=_condition_overrides(task, ref, pcfg))
    info = {"raise_m": float(cond.value), "free_leg_side": free_leg_side(ref)} if task.startswith("lean") else {}
    ros, traces = run_trials(policy, env, task, record=1, info=info)
    env.close()
    ro, tr = ros[0], traces[0]
    lab = load_labels(find_labels_file(labels_dir, saved["clip_id"]))
    if abs(lab.motion.fps * env_cfg.control_dt_s - 1.0) > 1e-6:
        raise SystemExit(f"error: labels at {lab.motion.fps} fps; the trace needs them at the control rate")
    k = np.minimum(tr.ref_step, len(lab.wm_target) - 1)
    side = "right" if info.get("free_leg_side") == "left" else "left"
    bodies, kind = SUPPORT[task]
    bodies = tuple(b.format(side=side) for b in bodies)
    elements = {n for n, kd in ro.info["scene_kinds"].items() if kd == kind}
    support = np.array([any(b in bodies and e in elements for b, e in c) for c in ro.contacts])
    target = np.asarray(lab.wm_target, dtype=float)[k]
    relaxed = np.nonzero((np.asarray(lab.wm_target) < 0.5).any(axis=0))[0]  # joints the labels ever relax
    w = tr.gate_w if tr.gate_w is not None else np.ones_like(target)
    w_ref = wm_on_reference(saved["wm"], ref, profile)[k]
    mean = (lambda a: a[:, relaxed].mean(axis=1)) if len(relaxed) else (lambda a: a.mean(axis=1))
    ok, detail = success(task, ro)
    out = {
        "run": str(run_dir), "task": task, "condition": cond.label, "seed": seed, "dt_s": env_cfg.control_dt_s,
        "joint_names": list(profile.joint_names), "relaxed_joints": [profile.joint_names[j] for j in relaxed],
        "w": w, "w_reference_states": w_ref, "label": target,
        "weightless_interval": np.asarray(lab.weightless_interval, dtype=bool)[k], "support_contact": support,
        "pelvis_z_m": ro.root_pos_m[:, 2], "ref_pelvis_z_m": ro.ref_root_pos_m[:, 2],
        "fell": bool(ro.fell), "steps": ro.num_steps, "success": bool(ok), "details": detail,
    }
    out["gate_open_step"] = _first(mean(w) < 0.5)
    out["wm_on_reference_open_step"] = _first(mean(w_ref) < 0.5)
    out["label_open_step"] = _first(mean(target) < 0.5)
    out["support_contact_step"] = _first(support)
    n0 = max(1, int(round(0.2 / env_cfg.control_dt_s)))
    active = slice(n0, out["label_open_step"] or len(w))  # after the first 0.2 s, while the labels say active
    out["w_min_first_0_2s"] = float(w[:n0].min())
    out["w_mean_first_0_2s"] = float(w[:n0].mean())
    out["w_mean_while_labels_active"] = float(w[active].mean()) if len(w[active]) else None
    out["mean_abs_w_minus_label"] = float(np.mean(np.abs(w - target)))
    out["mean_abs_w_ref_minus_label"] = float(np.mean(np.abs(w_ref - target)))
    return out


def summary(t: dict) -> dict:
    keys = ("run", "task", "condition", "seed", "steps", "fell", "success", "gate_open_step",
            "wm_on_reference_open_step", "label_open_step", "support_contact_step", "w_min_first_0_2s",
            "w_mean_first_0_2s", "w_mean_while_labels_active", "mean_abs_w_minus_label",
            "mean_abs_w_ref_minus_label", "relaxed_joints")
    return {k: t[k] for k in keys}


def plot_gate(path: Path, t: dict) -> None:
    """The figure of one trace (see the module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dt = t["dt_s"]
    T = t["steps"]
    ext = [0, T * dt, len(t["joint_names"]) - 0.5, -0.5]
    fig, ax = plt.subplots(4, 1, figsize=(12, 13), sharex=True)
    for a, key, title in ((ax[0], "w", "gate w_t on the robot's own states (what the torques got)"),
                          (ax[1], "w_reference_states", "WM output fed the reference's joint trajectory"),
                          (ax[2], "label", "labels of the reference (wm_target): 1 active, 0 weightless")):
        im = a.imshow(np.asarray(t[key]).T, aspect="auto", extent=ext, vmin=0, vmax=1, cmap="coolwarm_r",
                      interpolation="nearest")
        a.set_yticks(range(len(t["joint_names"])))
        a.set_yticklabels(t["joint_names"], fontsize=6)
        a.set_title(title)
    fig.colorbar(im, ax=ax[:3], fraction=0.02)
    a = ax[3]
    time = np.arange(T) * dt
    sel = [t["joint_names"].index(j) for j in t["relaxed_joints"]] or list(range(len(t["joint_names"])))
    a.plot(time, np.asarray(t["w"])[:, sel].mean(axis=1), label="mean w_t (robot states), relaxed joints")
    a.plot(time, np.asarray(t["w_reference_states"])[:, sel].mean(axis=1), "--", label="mean WM on reference states")
    a.plot(time, np.asarray(t["label"])[:, sel].mean(axis=1), "k:", label="mean label")
    a.fill_between(time, 0, 1, where=t["weightless_interval"], color="grey", alpha=0.2, label="weightless interval")
    a.fill_between(time, 0, 0.1, where=t["support_contact"], color="green", alpha=0.6, label="support reached")
    a2 = a.twinx()
    a2.plot(time, t["pelvis_z_m"], "m-", lw=1, label="pelvis z (robot)")
    a2.plot(time, t["ref_pelvis_z_m"], "m:", lw=1, label="pelvis z (reference)")
    a2.set_ylabel("pelvis height (m)")
    a2.legend(fontsize=7, loc="lower right")
    a.set_ylim(-0.02, 1.05)
    a.set_xlabel("time into the clip (s)")
    end = "fell" if t["fell"] else "clip end"
    a.set_title(f"{t['task']}, {t['condition']}: {end} at {T * dt:.2f} s, success {t['success']}")
    a.legend(fontsize=7, loc="lower left")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--task", required=True)
    ap.add_argument("--condition", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--labels", type=Path, default=None)
    ap.add_argument("--png", type=Path, default=None)
    a = ap.parse_args()
    t = gate_trace(a.run_dir, a.task, a.condition, a.seed, a.labels)
    plot_gate(a.png or a.run_dir / f"gate_{a.task}.png", t)
    print(json.dumps(summary(t), indent=2, default=str))


if __name__ == "__main__":
    main()
