"""The paper's evaluation protocol: three conditions per task, seeded trials with domain randomisation on.

Conditions (paper, "Metrics"; reference README §6):

| task | E¹ / E² / E³ condition | what changes |
|---|---|---|
| sit | chair seat 0.20 / 0.25 / 0.30 m | the SCENE: the trained clip's chair box gets that seat height |
| lie | bed incline 0° / 45° / 90° | the SCENE: the trained clip's bed boxes become ``bed(incline_deg)`` |
| lean-shoulder / lean-elbow | free leg raised 0.1 / 0.2 / 0.3 m, pushed | the trained clip's FREE LEG, raised so |

One reference: a policy is trained on one clip, and every condition meets that same clip. The paper's point is
that the baseline "learns a fixed motion trajectory" and fails when the chair height or bed incline changes — so
for sit and lie only the furniture changes. For lean the condition is the height of the non-weight-bearing leg,
which no scene expresses: the trained clip's free leg is raised to it (``lean_raise.lean_raise_reference``), the
rest of the motion and the wall unchanged, and the disturbance pushes go on that leg's knee.
``ProtocolConfig.condition_source`` gives the other readings: ``"demo"`` meets each condition with the demo clip
generated for it (``wmlabel.demo`` through the demo pipeline), ``"library"`` meets it with a motion-library run's
own trained clip for that condition where it has one (a matched clip: a separate row, not the paper's test).

Each trial starts at the clip's first frame and runs until the clip ends or the robot falls, judged as the paper
does by the robot, not by tracking error: a body other than the feet touches the ground, or the pelvis drops
below ``TerminationConfig.fall_pelvis_height_m`` (``env.config.evaluation_overrides``: no assistance, no
curriculum, tracking terminations off; tracking errors are metrics only); domain randomisation (the paper's table)
stays on, and random pushes run where the paper perturbs the robot, the lean task's free leg
(``ProtocolConfig.pushes`` switches them on or off for every task). Trials run in parallel batches of ``num_envs``
environments; batch b uses environment seed ``seed + b`` and each trial keeps its (seed, trial) in the records, so
a rerun with the same settings reproduces every trial.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch

from wmlabel.errors import InputError
from wmtrain.env.config import evaluation_overrides
from wmtrain.env.terminations import CONTACT_DISTANCE_M
from wmtrain.evaluate.conditions import CONDITIONS, Condition, conditions
from wmtrain.evaluate.metrics import tracking_errors
from wmtrain.evaluate.record import record_rerun
from wmtrain.evaluate.records import TrialRecord, json_safe
from wmtrain.evaluate.rollout import Rollout
from wmtrain.evaluate.success import TORSO_BODY, SuccessCriteria, free_leg_side_of, success

# The sim-to-sim reading (the paper trains in Isaac Gym and validates in MuJoCo): a model the policy was not trained
# on — the MJCF's 7 sole capsules per foot instead of the training's box feet, and MuJoCo's default mjOption solver
# settings (Newton, 100 iterations, 50 line-search iterations, tolerance 1e-8, pyramidal cones).
SIM2SIM_PHYSICS = {"foot_geoms": "capsules", "foot_box_contacts": True, "iterations": 100, "ls_iterations": 50,
                   "tolerance": 1e-8, "cone": "pyramidal"}


@dataclass
class ProtocolConfig:
    trials: int = 50  # per condition (paper)
    seed: int = 0
    num_envs: int = 50  # trials simulated in parallel
    randomization: bool = True  # the paper's domain randomisation table on
    # Random pushes on top of the randomisation. None: the paper's rule — it perturbs only the lean task (the free
    # leg, "disturbance resistance of the non-weight-bearing leg"); its table of randomised parameters has no
    # pushes, so sit and lie run without them. True/False forces them on/off for every task.
    pushes: bool | None = None
    lean_push_body: str = (
        "{side}_knee_link"  # disturbances on the free leg ({side}: left/right, found from the reference)
    )
    record_trials: int = 1  # rerun recordings of the first N trials of every condition (0: none)
    # "scene": the ONE trained clip meets every condition (sit/lie: the condition's furniture; lean: its free leg
    # raised to the condition's height); "demo": a generated demo clip per condition; "library": a motion-library
    # run's own trained clip per condition where it has one (else as "scene")
    condition_source: str = "scene"
    criteria: SuccessCriteria = field(default_factory=SuccessCriteria)
    # physics settings the trials run with instead of the run's (None: the run's own; SIM2SIM_PHYSICS: sim-to-sim)
    physics: dict | None = None

    def to_dict(self) -> dict:
        return asdict(self)


# ============================================================ condition scenes and references
def _box_like(box, **changes):
    b = copy.deepcopy(box)
    for k, v in changes.items():
        setattr(b, k, v)
    return b


def chair_scene(scene, seat_height_m: float):
    """``scene`` with every chair box replaced by one of the same footprint whose top is at ``seat_height_m``
    (standing on the ground); a scene without a chair gets ``preset("chair", seat_height_m=...)``."""
    from wmlabel.scene import preset

    if scene is None or not any(b.kind == "chair" for b in scene.boxes):
        return preset("chair", seat_height_m=seat_height_m)
    out = copy.deepcopy(scene)
    boxes = []
    for b in out.boxes:
        if b.kind == "chair":
            c, h = list(b.center_m), list(b.half_size_m)
            c[2], h[2] = seat_height_m / 2.0, seat_height_m / 2.0
            b = _box_like(b, center_m=c, half_size_m=h)
        boxes.append(b)
    out.boxes = boxes
    out.name = f"{scene.name}_chair{int(round(seat_height_m * 100)):03d}cm"
    return out


def bed_scene(scene, incline_deg: float):
    """``scene`` with its bed boxes replaced by ``preset("bed", incline_deg=...)``, moved so its seat box sits
    where the trained scene's seat did (the bed back is what the incline changes)."""
    from wmlabel.scene import preset

    new = preset("bed", incline_deg=incline_deg)
    if scene is None or not any(b.kind == "bed" for b in scene.boxes):
        return new
    old_beds = [b for b in scene.boxes if b.kind == "bed"]
    old_seat = next((b for b in old_beds if b.name == "bed_seat"), old_beds[0])
    new_seat = next(b for b in new.boxes if b.name == "bed_seat")
    shift = np.asarray(old_seat.center_m, dtype=float) - np.asarray(new_seat.center_m, dtype=float)
    shift[2] = 0.0
    out = copy.deepcopy(scene)
    out.boxes = [b for b in out.boxes if b.kind != "bed"] + [
        _box_like(b, center_m=(np.asarray(b.center_m) + shift).tolist()) for b in new.boxes
    ]
    out.name = f"{scene.name}_bed{int(round(incline_deg)):02d}deg"
    return out


def condition_reference(base_ref, cond: Condition, lean_refs: dict | None = None, profile=None):
    """The reference of one condition: the condition's generated demo clip when ``lean_refs`` (value →
    Reference, see ``demo_references``) has one (``condition_source="demo"``), else the ONE trained clip with the
    condition applied — sit/lie: its scene; lean: its free leg raised to the condition's height (needs
    ``profile``, the robot's, for the forward kinematics)."""
    if lean_refs is not None and cond.value in lean_refs:
        return lean_refs[cond.value]
    if cond.task == "sit":
        return _with_scene(base_ref, chair_scene(base_ref.scene, cond.value))
    if cond.task == "lie":
        return _with_scene(base_ref, bed_scene(base_ref.scene, cond.value))
    if profile is None:
        raise InputError(f"lean condition {cond.label} needs the robot profile to raise the free leg")
    from wmtrain.evaluate.lean_raise import lean_raise_reference

    return lean_raise_reference(base_ref, float(cond.value), profile)


def _with_scene(ref, scene):
    r = copy.copy(ref)
    r.scene = scene
    return r


def _demo_clip(task: str, value: float) -> tuple[dict, str]:
    """The demo pipeline's clip spec and clip id of one condition (``wmlabel.demo`` naming)."""
    if task == "sit":
        return {"task": "sit", "seat_height_m": float(value)}, f"demo_sit_{int(round(value * 100)):03d}cm"
    if task == "lie":
        return {"task": "lie", "incline_deg": float(value)}, f"demo_lie_{int(round(value)):02d}deg"
    contact = task.split("-", 1)[1]
    return {
        "task": "lean",
        "contact": contact,
        "raise_m": float(value),
    }, f"demo_lean_{contact}_{int(round(value * 100)):02d}cm"


def demo_references(task: str, out_dir: str | Path, profile, dt_s: float) -> dict:
    """Generate and label the demo clip of every condition of ``task`` (``wmlabel.demo`` through the demo
    pipeline, cached in ``out_dir``: a rerun skips what is up to date) → {condition value: Reference}."""
    from wmlabel.motion import load_labels
    from wmlabel.pipeline import pipelines_dir, run_pipeline
    from wmlabel.pipeline.config import pipeline_from_dict
    from wmlabel.tomlfile import read_toml
    from wmtrain.env.reference import reference_from_labels

    path = pipelines_dir() / "demo.toml"
    raw = read_toml(path, "pipeline file")
    values = CONDITIONS[task][0]
    raw["demo"]["clips"] = [_demo_clip(task, v)[0] for v in values]
    cfg = pipeline_from_dict(raw, path, out=Path(out_dir))
    summary = run_pipeline(cfg, executor="local", workers=1)
    refs = {}
    for v in values:
        clip_id = _demo_clip(task, v)[1]
        c = next((c for c in summary.clips if c.clip_id == clip_id), None)
        lab = c.outputs.get("annotate") if c is not None else None
        if not lab or not Path(lab).is_file():
            raise InputError(f"the demo pipeline did not label clip '{clip_id}'", out_dir)
        refs[v] = reference_from_labels(load_labels(lab), profile, dt_s)
    return refs


def free_leg_side(ref) -> str:
    """'left' or 'right': the leg whose ankle rises highest above its start in the reference (the free,
    non-supporting leg)."""
    return free_leg_side_of(ref.body_names, ref.body_pos_m)


# ============================================================ trials
def contact_pairs(
    model, data, body_names: list[str], element_of_geom: dict[int, str], max_dist_m: float = CONTACT_DISTANCE_M
) -> set[tuple[str, str]]:
    """(robot body, scene element) pairs touching in ``data`` (its contact list must be current)."""
    out = set()
    for i in range(data.ncon):
        c = data.contact[i]
        if c.dist > max_dist_m:
            continue
        g1, g2 = int(c.geom1), int(c.geom2)
        for a, b in ((g1, g2), (g2, g1)):
            if b in element_of_geom and a not in element_of_geom:
                out.add((body_names[model.geom_bodyid[a]], element_of_geom[b]))
    return out


def run_trials(
    policy, env, task: str, record: int = 0, info: dict | None = None, max_steps: int | None = None
) -> tuple[list[Rollout], list[SimpleNamespace]]:
    """One episode per environment of ``env`` from the clip's first frame (at most ``max_steps`` control steps) →
    a Rollout each (control rate; ``info`` joins every Rollout's ``info``), plus rerun-ready traces (qpos, the WM
    gate when the environment has one, and contacts per step) of the first ``record`` environments."""
    import mujoco

    from wmlabel.scene.model import scene_geom_ids

    N, r = env.num_envs, env.reference
    m = env.base_model
    element_of_geom = scene_geom_ids(m)
    body_names = [m.body(i).name for i in range(m.nbody)]
    kinds = {b.name: b.kind for b in (r.scene.boxes if r.scene is not None else [])}
    torso_id = m.body(TORSO_BODY).id
    gated = getattr(env, "torque_gate", None) is not None  # the WM gates the torques: record w_t

    def snapshot(ids):
        k = np.minimum(env.ref_step, r.num_steps - 1)
        for i in ids:
            s = env.sims[i]
            mujoco.mj_collision(s.model, s.data)  # contacts of the current state (the rollout back end leaves none)
            buf[i]["qpos"].append(env.qpos[i].copy())
            buf[i]["qvel"].append(env.qvel[i].copy())
            buf[i]["torso"].append(s.data.xquat[torso_id].copy())
            if gated:  # the gate the last step's torques got (ones at the episode's first state)
                buf[i]["w"].append(np.asarray(env.gate[i], dtype=np.float32).copy())
            buf[i]["body"].append(env.body_pos[i].copy())
            buf[i]["k"].append(int(k[i]))
            buf[i]["contacts"].append(contact_pairs(s.model, s.data, body_names, element_of_geom))

    buf = [{"qpos": [], "qvel": [], "body": [], "torso": [], "w": [], "k": [], "contacts": [], "rewards": []}
           for _ in range(N)]
    active = np.ones(N, dtype=bool)
    fell = np.zeros(N, dtype=bool)
    obs = env.reset()
    snapshot(range(N))
    with torch.inference_mode():
        for _ in range(min(env.max_episode_length, max_steps or env.max_episode_length)):
            obs, rew, dones, extras = env.step(policy(obs))
            done = dones.cpu().numpy().astype(bool)
            tout = extras["time_outs"].cpu().numpy().astype(bool)
            rw = rew.cpu().numpy()
            for i in np.nonzero(active)[0]:
                buf[i]["rewards"].append(float(rw[i]))
            fell |= active & done & ~tout
            active &= ~done  # the env was reset: its trial ended with the previous recorded state
            snapshot(np.nonzero(active)[0])
            if not active.any():
                break
    rollouts = [_rollout_of(env, b, bool(fell[i]), kinds, info) for i, b in enumerate(buf)]
    traces = [
        SimpleNamespace(qpos=np.array(b["qpos"]), ref_step=np.array(b["k"]),
                        rewards=np.array(b["rewards"][: max(len(b["qpos"]) - 1, 0)]), fell_at=None,
                        gate_w=np.array(b["w"]) if b["w"] else None, contacts=b["contacts"])
        for b in buf[:record]
    ]
    return rollouts, traces


def _rollout_of(env, b: dict, fell: bool, kinds: dict, info: dict | None) -> Rollout:
    """The Rollout of one environment's recorded steps ``b`` against the env's reference at the same phases."""
    r = env.reference
    q, v, k = np.array(b["qpos"]), np.array(b["qvel"]), np.array(b["k"])
    return Rollout(
        dt_s=env.dt,
        root_pos_m=q[:, 0:3],
        root_quat_wxyz=q[:, 3:7],
        root_lin_vel_m_s=v[:, 0:3],
        dof_pos_rad=q[:, env.qpos_adr],
        dof_vel_rad_s=v[:, env.dof_adr],
        body_pos_m=np.array(b["body"]),
        ref_root_pos_m=r.root_pos_m[k],
        ref_root_quat_wxyz=r.root_quat_wxyz[k],
        ref_root_lin_vel_m_s=r.root_lin_vel_m_s[k],
        ref_dof_pos_rad=r.dof_pos_rad[k],
        ref_dof_vel_rad_s=r.dof_vel_rad_s[k],
        ref_body_pos_m=r.body_pos_m[k],
        contacts=b["contacts"],
        fell=fell,
        body_names=list(r.body_names),
        joint_names=list(r.joint_names),
        info={"scene_kinds": kinds, "clip_id": r.clip_id, "steps_reference": r.num_steps, **(info or {})},
        torso_quat_wxyz=np.array(b["torso"]),
    )


def evaluate_run(
    run_dir: str | Path,
    task: str,
    cfg: ProtocolConfig,
    *,
    experiment: str | None = None,
    device: str = "cpu",
    work_dir: str | Path | None = None,
    record_dir: str | Path | None = None,
    progress=None,
    lean_refs: dict | None = None,
) -> list[TrialRecord]:
    """Run the protocol for one run directory (any kind: baseline, WM w/o ft, WM+ft) → one record per trial.

    ``work_dir`` caches the generated demo clips of ``condition_source="demo"``; ``record_dir`` receives the rerun
    recordings."""
    from wmlabel.robots import get_profile
    from wmtrain.env.reference import load_reference
    from wmtrain.runs import read_run

    run_dir = Path(run_dir)
    saved = read_run(run_dir)
    experiment = experiment or saved["kind"]
    from wmtrain.env.config import EnvConfig

    env_cfg = EnvConfig.from_dict(saved["env"])
    profile = get_profile(env_cfg.robot)
    base_ref = load_reference(saved["labels"], saved["clip_id"], profile, env_cfg.control_dt_s)
    if lean_refs is None and cfg.condition_source == "demo":
        lean_refs = demo_references(
            task, Path(work_dir or run_dir / "eval") / "conditions", profile, env_cfg.control_dt_s
        )
    trained = saved.get("clips", [saved["clip_id"]])
    records: list[TrialRecord] = []
    for cond in conditions(task):
        own = _demo_clip(task, cond.value)[1]
        if cfg.condition_source == "library" and own in trained:  # a library run's own clip for this condition
            ref = load_reference(saved["labels"], own, profile, env_cfg.control_dt_s)
        else:
            ref = condition_reference(base_ref, cond, lean_refs, profile)
        records += _condition_trials(run_dir, saved, experiment, task, cond, ref, cfg, device, record_dir, progress)
    return records


def _condition_overrides(task: str, ref, cfg: ProtocolConfig) -> dict:
    """Environment overrides of one condition: evaluation settings, randomisation on/off, pushes by
    :attr:`ProtocolConfig.pushes` (lean: on the free leg's knee)."""
    overrides: dict = evaluation_overrides()
    if not cfg.randomization:
        overrides.update(randomization={"enabled": False}, pushes={"enabled": False})
    else:
        pushed = task.startswith("lean") if cfg.pushes is None else bool(cfg.pushes)
        overrides.update(randomization={"enabled": True}, pushes={"enabled": pushed})
    if cfg.physics:
        overrides["physics"] = dict(cfg.physics)
    if task.startswith("lean"):
        overrides["pushes"] = {
            **overrides.get("pushes", {}),
            "body": cfg.lean_push_body.format(side=free_leg_side(ref)),
        }
    return overrides


def _condition_trials(run_dir, saved, experiment, task, cond, ref, cfg: ProtocolConfig, device, record_dir, progress):
    """``cfg.trials`` trials of one condition in batches of ``cfg.num_envs`` → their records (and recordings)."""
    from wmtrain.runs import load_run_policy

    overrides = _condition_overrides(task, ref, cfg)
    where = f"{ref.clip_id} in {ref.scene.name if ref.scene is not None else 'flat'}"
    info = {}
    if task.startswith("lean"):
        info = {"raise_m": float(cond.value), "free_leg_side": free_leg_side(ref)}
        where += f", free leg raised {cond.value:g} m"
    records, done, batch = [], 0, 0
    while done < cfg.trials:
        n = min(cfg.num_envs, cfg.trials - done)
        seed = cfg.seed + batch
        policy, env = load_run_policy(
            run_dir, reference=ref, num_envs=n, device=device, seed=seed, env_overrides=overrides
        )
        rec_n = max(0, min(cfg.record_trials - done, n)) if record_dir is not None else 0
        rollouts, traces = run_trials(policy, env, task, record=rec_n, info=info)
        for j, ro in enumerate(rollouts):
            ok, detail = success(task, ro, cfg.criteria)
            records.append(
                TrialRecord(
                    experiment,
                    saved["kind"],
                    str(run_dir),
                    task,
                    cond.label,
                    cond.index,
                    float(cond.value),
                    cond.unit,
                    done + j,
                    seed,
                    bool(ok),
                    bool(ro.fell),
                    ro.num_steps,
                    **tracking_errors(ro).to_dict(),
                    details=json_safe(detail),
                    reference=where,
                )
            )
        for j, tr in enumerate(traces):
            name = f"{_slug(experiment)}_{task}_E{cond.index + 1}_trial{done + j:03d}.rrd"
            record_rerun(env, tr, Path(record_dir) / name)
        env.close()
        done += n
        batch += 1
        if progress is not None:
            progress(n)
    return records


def _slug(s: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in s).strip("_").lower()
