"""The deployable actor of a run: TorchScript + ONNX of the deterministic policy and its I/O description."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

from wmlabel import dataset as wds
from wmlabel.log import ONNX_TORCHVISION_NOTES, drop_log_records, warn
from wmtrain.env import observations as obs_mod


def export_actor(runner, env, run_dir: str | Path) -> list[Path]:
    """``exported/policy.pt`` (TorchScript), ``policy.onnx`` and ``policy.json`` (observation layout, action
    scale, default pose, gains; joint order = the profile's) of ``runner``'s actor; returns the files."""
    out = Path(run_dir) / "exported"
    runner.export_policy_to_jit(str(out), "policy.pt")
    files = [out / "policy.pt"]
    try:
        with warnings.catch_warnings():
            # torch.onnx.export traces through torch.export, whose pytree code still calls its own deprecated
            # LeafSpec check; the exported graph is unaffected (tests compare it with the TorchScript actor)
            warnings.filterwarnings(
                "ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated", category=FutureWarning
            )
            with drop_log_records(*ONNX_TORCHVISION_NOTES):
                runner.export_policy_to_onnx(str(out), "policy.onnx")
        files.append(out / "policy.onnx")
    except Exception as exc:  # ONNX export depends on optional exporter pieces; TorchScript is always there
        warn(f"ONNX export failed ({exc}); TorchScript written")
    K = env.num_actions
    desc = {
        "input": "concatenation of the actor observation groups " + str(runner.cfg["obs_groups"]["actor"]),
        "actor_frame": [{"name": n, "offset": o, "size": s} for n, o, s in obs_mod.layout(obs_mod.actor_terms(K))],
        "history_steps": env.cfg.history_steps,
        "actor_size": obs_mod.actor_size(K, env.cfg.history_steps) + env.extra_obs_dim,
        "output": _output_rule(env.cfg),
        "residual_actions": env.cfg.residual_actions,
        "ankle_tilt_feedback": env.cfg.ankle_tilt_feedback,
        "joint_names": list(env.profile.joint_names),
        "default_pose_rad": env.default_dof.tolist(),
        "action_scale_rad": env.action_scale.tolist(),
        "kp_nm_rad": env.kp_nominal.tolist(),
        "kd_nm_s_rad": env.kd_nominal.tolist(),
        "control_dt_s": env.cfg.control_dt_s,
    }
    wds.atomic_write_text(out / "policy.json", json.dumps(desc, indent=2))
    files.append(out / "policy.json")
    return files


def _output_rule(cfg) -> str:
    """How the actor's output becomes joint targets, in words (deployment has to do the same)."""
    base = "reference_dof_pos_rad(t)" if cfg.residual_actions else "default_pose_rad"
    rule = f"action a (K); joint targets q* = {base} + action_scale_rad ⊙ a"
    if cfg.ankle_tilt_feedback:
        rule += (f"; both ankle_pitch targets += {cfg.ankle_tilt_feedback:g} · (g_x − ĝ_x), g the gravity direction "
                 "in the pelvis frame, ĝ the reference's")
    return rule + "; PD in the motors"
