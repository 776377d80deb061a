"""The evaluation protocol: condition scenes, contacts and trial records, and a tiny finetune + eval run."""

from __future__ import annotations

import csv
import json

import mujoco
import numpy as np
import pytest
import torch
from test_env import make_env, make_labels, quiet_cfg
from typer.testing import CliRunner

from wmtrain.evaluate.protocol import (
    ProtocolConfig,
    bed_scene,
    chair_scene,
    conditions,
    contact_pairs,
    free_leg_side,
    run_trials,
)
from wmtrain.evaluate.records import TrialRecord, summarize

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_conditions_are_the_papers():
    assert [c.value for c in conditions("sit")] == [0.20, 0.25, 0.30]
    assert [c.value for c in conditions("lie")] == [0.0, 45.0, 90.0]
    assert (
        [c.value for c in conditions("lean-elbow")] == [0.1, 0.2, 0.3] == [c.value for c in conditions("lean-shoulder")]
    )
    assert conditions("sit")[0].label == "chair 0.20 m"
    assert ProtocolConfig().trials == 50


def test_chair_scene_changes_only_the_seat_height():
    from wmlabel.scene import Box, preset

    base = preset("chair", seat_height_m=0.25)
    base.boxes.append(Box(name="wall", center_m=[0.0, 1.0, 1.0], half_size_m=[1.0, 0.05, 1.0], kind="wall"))
    out = chair_scene(base, 0.20)
    seat0, seat = base.boxes[0], out.boxes[0]
    assert seat.top_height_m() == pytest.approx(0.20)
    assert seat.center_m[:2] == pytest.approx(seat0.center_m[:2]) and seat.half_size_m[:2] == pytest.approx(
        seat0.half_size_m[:2]
    )
    assert out.boxes[1].center_m == base.boxes[1].center_m  # the wall is untouched
    assert base.boxes[0].top_height_m() == pytest.approx(0.25)  # the input scene is not modified
    assert chair_scene(None, 0.3).boxes[0].top_height_m() == pytest.approx(0.3)  # no chair → the preset


def test_bed_scene_changes_the_incline_at_the_trained_place():
    from wmlabel.scene import preset

    base = preset("bed", incline_deg=45.0)
    for b in base.boxes:
        b.center_m = (np.asarray(b.center_m) + [0.2, 0.1, 0.0]).tolist()
    flat = bed_scene(base, 0.0)
    seat = next(b for b in flat.boxes if b.name == "bed_seat")
    assert seat.center_m == pytest.approx(next(b for b in base.boxes if b.name == "bed_seat").center_m)
    back0 = next(b for b in base.boxes if b.name == "bed_back")
    back = next(b for b in flat.boxes if b.name == "bed_back")
    ref = next(b for b in preset("bed", incline_deg=0.0).boxes if b.name == "bed_back")
    assert back.quat_wxyz == pytest.approx(ref.quat_wxyz) and not np.allclose(back.quat_wxyz, back0.quat_wxyz)


def test_contact_pairs_name_robot_bodies_and_scene_elements(g1):
    from wmlabel.scene import preset
    from wmlabel.scene.model import build_model, scene_geom_ids

    m = build_model(g1, preset("chair", seat_height_m=0.25))
    d = mujoco.MjData(m)
    names = [m.body(i).name for i in range(m.nbody)]
    d.qpos[:] = g1.qpos_from(
        np.array([0.0, 0.0, g1.default_root_height_m - 0.02]), np.array([1.0, 0, 0, 0]), g1.default_pose_rad
    )
    mujoco.mj_forward(m, d)
    pairs = contact_pairs(m, d, names, scene_geom_ids(m))
    assert {b for b, e in pairs if e == "ground"} <= {"left_ankle_roll_link", "right_ankle_roll_link"}
    assert any(e == "ground" for _, e in pairs)
    d.qpos[2] += 0.5  # lifted: touches nothing
    mujoco.mj_forward(m, d)
    assert contact_pairs(m, d, names, scene_geom_ids(m)) == set()


def test_run_trials_records_one_episode_per_env_against_its_reference(g1):
    from wmlabel.scene import preset

    env = make_env(g1, quiet_cfg(), num_envs=2, num_frames=30, scene=preset("chair", seat_height_m=0.25))
    ros, traces = run_trials(lambda obs: torch.zeros(2, g1.num_dof), env, "sit", record=1)
    r = env.reference
    assert len(ros) == 2 and len(traces) == 1
    for ro in ros:
        n = ro.num_steps
        assert ro.fell or n == r.num_steps - 1  # survivors: every step until the clip's end
        np.testing.assert_allclose(ro.ref_dof_pos_rad, r.dof_pos_rad[:n])  # phase 0, 1, 2, ...
        np.testing.assert_allclose(ro.root_pos_m[0], r.root_pos_m[0], atol=1e-9)  # starts at the clip's first frame
        assert ro.info["scene_kinds"] == {"seat": "chair"}
        assert len(ro.contacts) == n and any(("left_ankle_roll_link", "ground") in c for c in ro.contacts)
    assert traces[0].qpos.shape == (ros[0].num_steps, env.base_model.nq)


def test_free_leg_is_the_raised_one(g1):
    from types import SimpleNamespace

    names = ["left_ankle_roll_link", "right_ankle_roll_link"]
    pos = np.zeros((10, 2, 3))
    pos[5, 1, 2] = 0.3
    assert free_leg_side(SimpleNamespace(body_names=names, body_pos_m=pos)) == "right"
    pos[6, 0, 2] = 0.4
    assert free_leg_side(SimpleNamespace(body_names=names, body_pos_m=pos)) == "left"


@pytest.mark.parametrize(
    "task, pushes, expected",
    [("sit", None, False), ("lie", None, False), ("lean-elbow", None, True), ("sit", True, True),
     ("lean-shoulder", False, False)],
)
def test_pushes_follow_the_paper_unless_asked(task, pushes, expected):
    """The paper perturbs only the lean task's free leg; its randomisation table (sit, lie) has no pushes."""
    from types import SimpleNamespace

    from wmtrain.env.config import EnvConfig, merge_overrides
    from wmtrain.evaluate.protocol import _condition_overrides

    names = ["left_ankle_roll_link", "right_ankle_roll_link"]
    pos = np.zeros((4, 2, 3))
    pos[2, 0, 2] = 0.3
    ref = SimpleNamespace(body_names=names, body_pos_m=pos)
    over = _condition_overrides(task, ref, ProtocolConfig(pushes=pushes))
    cfg = EnvConfig.from_dict(merge_overrides(EnvConfig().to_dict(), over))
    assert cfg.pushes.enabled is expected and cfg.randomization.enabled
    assert cfg.pushes.body == ("left_knee_link" if task.startswith("lean") else "pelvis")
    off = _condition_overrides(task, ref, ProtocolConfig(randomization=False, pushes=True))
    assert off["pushes"]["enabled"] is False and off["randomization"]["enabled"] is False


def test_sim2sim_runs_the_trials_on_capsule_feet_and_mujocos_default_solver(g1):
    from wmtrain.env.config import EnvConfig, merge_overrides
    from wmtrain.evaluate.protocol import SIM2SIM_PHYSICS, _condition_overrides

    trained = EnvConfig.from_dict(merge_overrides(EnvConfig().to_dict(), {"physics": {"iterations": 20}}))
    assert trained.physics.foot_geoms == "box"
    over = _condition_overrides("sit", None, ProtocolConfig(physics=SIM2SIM_PHYSICS))
    cfg = EnvConfig.from_dict(merge_overrides(trained.to_dict(), over))
    assert cfg.physics.foot_geoms == "capsules" and cfg.physics.iterations == 100
    m = mujoco.MjModel.from_xml_string("<mujoco/>")  # MuJoCo's own defaults
    assert (cfg.physics.iterations, cfg.physics.ls_iterations, cfg.physics.tolerance) == (
        m.opt.iterations, m.opt.ls_iterations, m.opt.tolerance)
    assert "physics" not in _condition_overrides("sit", None, ProtocolConfig())


def test_a_library_run_meets_every_condition_with_its_first_clip_unless_asked(g1, tmp_path, monkeypatch):
    from wmlabel import dataset as wds
    from wmlabel.motion import save_labels
    from wmlabel.scene import preset
    from wmtrain.evaluate import protocol

    labels = tmp_path / "labels"
    for cid, h in (("demo_sit_025cm", 0.25), ("demo_sit_020cm", 0.20)):
        lab = make_labels(g1, 20, clip_id=cid, scene=preset("chair", seat_height_m=h))
        save_labels(lab, wds.clip_path(labels, cid))
    run = tmp_path / "run"
    run.mkdir()
    saved = {"kind": "baseline", "labels": str(labels), "clip_id": "demo_sit_025cm",
             "clips": ["demo_sit_025cm", "demo_sit_020cm"], "env": quiet_cfg().to_dict()}
    (run / "run.json").write_text(json.dumps(saved))
    seen = []

    def fake_trials(run_dir, saved, experiment, task, cond, ref, cfg, *rest):
        seen.append((cond.value, ref.clip_id, round(float(ref.root_pos_m[0, 2]), 3)))
        return []

    monkeypatch.setattr(protocol, "_condition_trials", fake_trials)
    protocol.evaluate_run(run, "sit", ProtocolConfig())
    one = list(seen)
    seen.clear()
    protocol.evaluate_run(run, "sit", ProtocolConfig(condition_source="library"))
    assert [c for _, c, _ in one] == ["demo_sit_025cm"] * 3  # one reference: the first trained clip
    # matched (a separate reading): the library's own 0.20 m clip for the 0.20 m chair, the first clip elsewhere
    assert [c for _, c, _ in seen] == ["demo_sit_020cm", "demo_sit_025cm", "demo_sit_025cm"]


def test_summarize_means_and_rates():
    def rec(exp, ci, ok, e):
        return TrialRecord(exp, "baseline", "r", "sit", "c", ci, 0.2, "m", 0, 0, ok, False, 10, e, e, e, e, e, e, "{}")

    recs = [rec("a", 0, True, 1.0), rec("a", 0, False, 3.0), rec("a", 1, True, 2.0), rec("a", 2, False, 2.0)]
    tracking, rates = summarize(recs, "sit")
    assert tracking["a"]["E_mpjpe"] == pytest.approx(2.0)
    assert rates["a"] == [0.5, 1.0, 0.0]


def _save_tiny_wm(g1, path):
    from wmtrain.wm.checkpoint import save_checkpoint
    from wmtrain.wm.config import WMConfig
    from wmtrain.wm.model import build_model

    cfg = WMConfig(hidden_sizes=[8, 8], lstm_layers=1)
    torch.manual_seed(0)
    model = build_model(cfg, g1.num_dof)
    save_checkpoint(
        path,
        {
            "config": cfg.to_dict(),
            "model_state": model.state_dict(),
            "optimizer_state": None,
            "epoch": 0,
            "robot": "g1_23dof",
            "joint_names": list(g1.joint_names),
            "timestep_hz": 50.0,
            "split": {},
            "best": {},
            "version": 1,
        },
    )
    return path


def test_tiny_finetune_and_eval_end_to_end(g1, tmp_path):
    import pyarrow.parquet as pq

    from wmlabel import dataset as wds
    from wmlabel.motion import save_labels
    from wmlabel.scene import preset
    from wmtrain.cli import app
    from wmtrain.ppo import checkpoints

    labels = tmp_path / "labels"
    save_labels(
        make_labels(g1, 30, clip_id="sitclip", scene=preset("chair", seat_height_m=0.25)),
        wds.clip_path(labels, "sitclip"),
    )
    wm = _save_tiny_wm(g1, tmp_path / "wm.pt")
    cli = CliRunner()
    s1, ft, noft, ev = tmp_path / "s1", tmp_path / "ft", tmp_path / "noft", tmp_path / "ev"
    res = cli.invoke(
        app, ["ppo", str(labels), "--clip", "sitclip", "--out", str(s1), "--num-envs", "2", "--iterations", "1"]
    )
    assert res.exit_code == 0, res.output
    res = cli.invoke(
        app,
        [
            "ppo",
            str(labels),
            "--clip",
            "sitclip",
            "--out",
            str(noft),
            "--num-envs",
            "2",
            "--iterations",
            "1",
            "--wm",
            str(wm),
        ],
    )
    assert res.exit_code == 0, res.output
    assert json.loads((noft / "run.json").read_text())["kind"] == "wm_no_ft"
    res = cli.invoke(
        app, ["finetune", str(s1), "--wm", str(wm), "--out", str(ft), "--iterations", "1", "--num-envs", "2"]
    )
    assert res.exit_code == 0, res.output
    saved = json.loads((ft / "run.json").read_text())
    assert saved["kind"] == "wm_ft" and saved["stage1_run"] == str(s1.resolve())
    assert [p.name for p in checkpoints(ft)][-1] == "model_1.pt"  # numbering continues after stage 1's model_0
    ck = torch.load(checkpoints(ft)[-1], weights_only=True)
    assert (
        ck["actor_state_dict"]["mlp.0.weight"].shape[1]
        == torch.load(checkpoints(s1)[-1], weights_only=True)["actor_state_dict"]["mlp.0.weight"].shape[1] + g1.num_dof
    )

    res = cli.invoke(
        app,
        [
            "eval",
            str(s1),
            "--task",
            "sit",
            "--trials",
            "2",
            "--compare",
            str(noft),
            "--compare",
            str(ft),
            "--out",
            str(ev),
        ],
    )
    assert res.exit_code == 0, res.output
    rows = list(csv.reader((ev / "tracking.csv").open()))
    assert rows[0][1] == "E_mpjpe (m)" and [r[0] for r in rows[1:]] == ["baseline", "WM w/o ft", "WM+ft"]
    srows = list(csv.reader((ev / "success.csv").open()))
    assert srows[0][1:] == ["E1_succ (chair 0.20 m)", "E2_succ (chair 0.25 m)", "E3_succ (chair 0.30 m)"]
    t = pq.read_table(ev / "trials.parquet").to_pydict()
    assert len(t["trial"]) == 3 * 3 * 2 and set(t["condition_value"]) == {0.20, 0.25, 0.30}
    for name, row in zip(["baseline", "WM w/o ft", "WM+ft"], rows[1:], strict=True):
        vals = [v for e, v in zip(t["experiment"], t["E_mpjpe"], strict=True) if e == name]
        assert float(row[1]) == pytest.approx(np.mean(vals))
        rates = [float(x) for x in next(r for r in srows if r[0] == name)[1:]]
        for ci in range(3):
            oks = [
                s
                for e, c, s in zip(t["experiment"], t["condition_index"], t["success"], strict=True)
                if e == name and c == ci
            ]
            assert rates[ci] == pytest.approx(np.mean(oks))
    assert all("pelvis_chair_fraction" in json.loads(d) for d in t["details"])
    assert len(list((ev / "recordings").glob("*.rrd"))) == 3 * 3
    assert (ev / "tables.md").read_text().count("| baseline |") == 2


@pytest.mark.parametrize("task", ["sit", "lie", "lean-elbow", "lean-shoulder"])
def test_demo_condition_clips_are_named_as_the_demo_names_them(task):
    from wmlabel.demo import generate
    from wmtrain.evaluate.protocol import _demo_clip

    for c in conditions(task):
        spec, clip_id = _demo_clip(task, c.value)
        params = {k: v for k, v in spec.items() if k != "task"}
        clip = generate(spec["task"], **params)[0]
        assert getattr(clip, "clip_id", None) == clip_id
        assert spec.get("seat_height_m", spec.get("incline_deg", spec.get("raise_m"))) == c.value


def _task_labels(g1, task: str, T: int = 40):
    """Tiny labels for a task's end-to-end run: standing, with a bed (lie) or a wall on the left and the right
    foot lifted from frame 10 to 20 (lean)."""
    from conftest import standing_motion

    from wmlabel.scene import preset

    m = standing_motion(g1, T, 50.0, task.replace("-", "_"))
    if task == "lie":
        return make_labels(g1, motion=m, scene=preset("bed", incline_deg=45.0))
    ramp = np.clip((np.arange(T) - 10) / 10.0, 0.0, 1.0)[:, None]
    J = [g1.joint_names.index(j) for j in ("right_hip_pitch", "right_knee", "right_ankle_pitch")]
    m.dof_pos_rad[:, J] += ramp * np.array([-0.6, 1.0, -0.4])
    m.dof_vel_rad_s = None
    m.__post_init__()
    return make_labels(g1, motion=m, scene=preset("wall", distance_m=0.45, side="left"))


def test_lean_conditions_raise_the_trained_clips_free_leg(g1):
    from wmtrain.env.reference import reference_from_labels
    from wmtrain.evaluate.lean_raise import lean_raise_reference
    from wmtrain.evaluate.protocol import condition_reference

    ref = reference_from_labels(_task_labels(g1, "lean-elbow"), g1, 0.02)
    b = ref.body_names.index("right_ankle_roll_link")
    J = [g1.joint_names.index(j) for j in ("right_hip_pitch", "right_knee", "right_ankle_pitch")]
    other = [j for j in range(g1.num_dof) if j not in J]
    for cond in conditions("lean-elbow"):
        r = condition_reference(ref, cond, None, g1)
        z = r.body_pos_m[:, b, 2]
        assert z.max() - z[0] == pytest.approx(cond.value, abs=0.003)  # the condition's raise
        np.testing.assert_array_equal(r.dof_pos_rad[:, other], ref.dof_pos_rad[:, other])  # the rest: the same clip
        np.testing.assert_array_equal(r.root_pos_m, ref.root_pos_m)
        assert r.scene is ref.scene and r.num_steps == ref.num_steps
    with pytest.raises(Exception, match="cannot be raised"):
        lean_raise_reference(ref, 2.0, g1)


def _tiny_train(cli, app, labels, clip, s1, ft, wm):
    res = cli.invoke(app, ["ppo", str(labels), "--clip", clip, "--out", str(s1), "--num-envs", "2",
                           "--iterations", "1"])
    assert res.exit_code == 0, res.output
    res = cli.invoke(app, ["finetune", str(s1), "--wm", str(wm), "--out", str(ft), "--iterations", "1",
                           "--num-envs", "2"])
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("task", ["lie", "lean-elbow", "lean-shoulder"])
def test_tiny_train_finetune_and_eval_end_to_end_per_task(g1, tmp_path, task):
    """Stage 1 and fine-tuning for one iteration each on the task's clip, then the protocol with one trial per
    condition: every condition meets the ONE trained clip, the records carry the task's success details."""
    import pyarrow.parquet as pq

    from wmlabel import dataset as wds
    from wmlabel.motion import save_labels
    from wmtrain.cli import app

    clip = task.replace("-", "_")
    labels = tmp_path / "labels"
    save_labels(_task_labels(g1, task), wds.clip_path(labels, clip))
    wm = _save_tiny_wm(g1, tmp_path / "wm.pt")
    cli = CliRunner()
    s1, ft, ev = tmp_path / "s1", tmp_path / "ft", tmp_path / "ev"
    _tiny_train(cli, app, labels, clip, s1, ft, wm)
    assert json.loads((ft / "run.json").read_text())["env"]["terminations"]["mode"] == "robot"
    res = cli.invoke(app, ["eval", str(s1), "--task", task, "--trials", "1", "--compare", str(ft), "--out", str(ev),
                           "--record", "0"])
    assert res.exit_code == 0, res.output
    t = pq.read_table(ev / "trials.parquet").to_pylist()
    assert len(t) == 2 * 3 and [r["condition_index"] for r in t] == [0, 1, 2, 0, 1, 2]
    assert {r["experiment"] for r in t} == {"baseline", "WM+ft"}
    assert all(r["reference"].startswith(f"{clip} in ") for r in t)  # one reference for every condition
    details = [json.loads(r["details"]) for r in t]
    if task == "lie":
        assert {r["condition_value"] for r in t} == {0.0, 45.0, 90.0}
        assert len({r["reference"] for r in t}) == 3  # the bed changes with the condition
        assert all("torso_bed_fraction" in d and "root_speed_rms_m_s" in d for d in details)
    else:
        assert [d["raise_target_m"] for d in details] == [0.1, 0.2, 0.3] * 2
        assert all(d["free_leg_side"] == "right" and "free_leg_clear_fraction" in d for d in details)
        assert all("free leg raised" in r["reference"] for r in t)
    assert not (ev / "conditions").exists()  # no demo clip was generated: the trained clip meets every condition
    rrd = tmp_path / "ft.rrd"
    res = cli.invoke(app, ["play", str(ft), "--save", str(rrd), "--steps", "5"])
    assert res.exit_code == 0, res.output
    assert "mean gate w" in res.output and rrd.read_bytes()[:4] == b"RRF2"


def test_play_colours_each_joint_by_its_gate(g1):
    from wmtrain.evaluate.record import ACTIVE_RGB, WEIGHTLESS_RGB, gate_colors, geom_joint_index

    np.testing.assert_array_equal(gate_colors([1.0, 0.0]), [ACTIVE_RGB, WEIGHTLESS_RGB])
    mid = gate_colors(0.5)
    assert all(min(a, b) <= c <= max(a, b) for a, b, c in zip(ACTIVE_RGB, WEIGHTLESS_RGB, mid, strict=True))
    m = g1.model
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0]
    idx = geom_joint_index(m, geoms, list(g1.joint_names))
    for g, j in zip(geoms, idx, strict=True):
        body = m.body(int(m.geom_bodyid[g])).name
        if body == "pelvis":
            assert j == -1
        elif body == "left_knee_link":
            assert g1.joint_names[j] == "left_knee"  # the knee's geoms take the knee's gate
