"""`wmlabel run`: the staged pipeline end to end on short demo clips — labels, skips, failures, Ray."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from wmlabel.errors import InputError
from wmlabel.motion import load_labels
from wmlabel.pipeline import load_pipeline, run_pipeline
from wmlabel.pipeline.manifest import ERRORS_NAME, load_manifest

# short clips (the phases of each task at their shortest) generated at 30 fps, labelled at 50 fps
PIPELINE = """
name = "demo-test"
output = "{out}"
[demo]
clips = [
  { task = "sit", seat_height_m = 0.25, duration_s = 4.0, fps = 30.0 },
  { task = "lie", incline_deg = 45.0, duration_s = 7.0, fps = 30.0 },
  { task = "lean", contact = "elbow", raise_m = 0.2, duration_s = 5.0, fps = 30.0 },
]
[stages.retarget]
fps = 50
[stages.smooth]
[stages.annotate]
support_rule = "load"
"""


def _write(tmp: Path, text: str, name: str = "p.toml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pipe")
    out = tmp / "out"
    cfg = load_pipeline(_write(tmp, PIPELINE.replace("{out}", str(out))))
    summary = run_pipeline(cfg, workers=1, show_progress=False)
    return tmp, out, cfg, summary


def _labels(out: Path, clip: str):
    return load_labels(out / "labels" / f"{clip}.parquet")


def _state(lab, joint_names):
    """Per interval frame: frozenset of active joints."""
    idx = np.flatnonzero(lab.weightless_interval)
    return [frozenset(n for n, a in zip(joint_names, lab.joint_active[t], strict=True) if a) for t in idx]


LEGS = {
    f"{s}_{j}"
    for s in ("left", "right")
    for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
}


def test_demo_labels_have_the_papers_joint_sets(demo_run, g1):
    _, out, _, summary = demo_run
    assert not summary.failed, summary.errors
    names = list(g1.joint_names)

    def arm(side):
        return {f"{side}_shoulder_pitch", f"{side}_shoulder_roll", f"{side}_shoulder_yaw", f"{side}_elbow"}

    def leg(side):
        return {j for j in LEGS if j.startswith(side)}

    waist = {"waist_yaw", "waist_roll", "waist_pitch"}

    sit = _labels(out, "demo_sit_025cm")
    states = _state(sit, names)
    assert states, "sit: no weightless interval"
    # seated: only waist yaw active; legs and waist roll/pitch weightless (load rule)
    assert frozenset({"waist_yaw"}) in states
    assert sum(s == {"waist_yaw"} for s in states) > 0.5 * len(states)
    assert "pelvis" in sit.contact_bodies[-1]

    lie = _labels(out, "demo_lie_45deg")
    states = _state(lie, names)
    w = np.flatnonzero(lie.weightless_interval)
    pelvis_only = [t for t in w if "torso_link" not in lie.contact_bodies[t]]
    back = [t for t in w if "torso_link" in lie.contact_bodies[t]]
    assert pelvis_only and back, "lie: needs a pelvis-only phase, then the back on the bed"
    for t in pelvis_only:  # while only the pelvis touches: waist roll/pitch weightless
        act = {n for n, a in zip(names, lie.joint_active[t], strict=True) if a}
        assert not ({"waist_roll", "waist_pitch"} & act)
    active_on_back = [{n for n, a in zip(names, lie.joint_active[t], strict=True) if a} for t in back]
    assert all({"waist_roll", "waist_pitch"} <= act for act in active_on_back)
    assert max(pelvis_only) < min(back)

    lean = _labels(out, "demo_lean_elbow_20cm")
    states = _state(lean, names)
    want = frozenset(arm("left") | waist | leg("left"))
    # the free foot is up before the lean, so the whole interval has the paper's lean joint set
    assert sum(s == want for s in states) >= 0.95 * len(states)
    last = np.flatnonzero(lean.weightless_interval)[-1]
    assert "left_elbow_link" in lean.contact_bodies[last]
    assert not ({"right_ankle_roll_link"} & set(lean.contact_bodies[last]))
    # provenance: the demo is marked synthetic all the way to the labels
    assert lean.motion.metadata["source"]["synthetic"] is True


def test_rerun_skips_every_clip_and_param_change_reruns_only_downstream(demo_run):
    tmp, out, cfg, first = demo_run
    mtimes = {p: p.stat().st_mtime_ns for p in out.rglob("*.parquet")}
    again = run_pipeline(cfg, workers=1, show_progress=False)
    assert len(again.clips) == 3
    assert all(set(c.status.values()) == {"skipped"} for c in again.clips)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.parquet")} == mtimes
    assert again.frames == first.frames and again.weightless_fraction == pytest.approx(first.weightless_fraction)

    # a changed annotate parameter reruns annotate only, into a copy of the output
    out2 = tmp / "out2"
    shutil.copytree(out, out2)
    text = PIPELINE.replace("{out}", str(out2)).replace('support_rule = "load"', 'support_rule = "contact"')
    changed = run_pipeline(load_pipeline(_write(tmp, text, "p2.toml")), workers=1, show_progress=False)
    for c in changed.clips:
        assert c.status == {"retarget": "skipped", "smooth": "skipped", "annotate": "done"}
    # the literal contact rule keeps the sitting robot's feet in C(t): its legs become active
    sit = load_labels(out2 / "labels" / "demo_sit_025cm.parquet")
    assert sit.joint_active[sit.weightless_interval][:, :12].all()


def test_broken_input_is_reported_and_the_rest_completes(demo_run, tmp_path):
    _, out, _, _ = demo_run
    bad_dir = tmp_path / "more"
    bad_dir.mkdir()
    (bad_dir / "broken.npz").write_bytes(b"this is not a zip file")
    out3 = tmp_path / "out3"
    shutil.copytree(out, out3)
    text = PIPELINE.replace("{out}", str(out3)) + f'\n[inputs]\npaths = ["{bad_dir}"]\n'
    summary = run_pipeline(load_pipeline(_write(tmp_path, text)), workers=1, show_progress=False)
    assert summary.failed
    (err,) = summary.errors
    assert err["file"].endswith("broken.npz") and err["stage"] == "ingest" and "npz" in err["error"]
    lines = (out3 / ERRORS_NAME).read_text().splitlines()
    assert len(lines) == 1 and "broken.npz" in lines[0]
    assert len([c for c in summary.clips if c.status["annotate"] in ("done", "skipped")]) == 3
    assert not list((out3 / "retarget").glob("broken*"))
    # the failure is not remembered as done: the next run tries it again
    assert not any(k.endswith("broken.npz") for k in load_manifest(out3))
    assert len(load_manifest(out3)) == 3

    # a scene file that does not exist fails that clip's annotate stage only; its stale labels go
    text += '\n[[scenes.rules]]\nmatch = "demo_lean*"\nscene = "' + str(tmp_path / "missing.toml") + '"\n'
    summary = run_pipeline(load_pipeline(_write(tmp_path, text, "p3.toml")), workers=1, show_progress=False)
    by = {c.clip_id: c.status for c in summary.clips}
    assert by["demo_lean_elbow_20cm"] == {"retarget": "skipped", "smooth": "skipped", "annotate": "failed"}
    assert by["demo_sit_025cm"]["annotate"] == "skipped"
    assert {e["stage"] for e in summary.errors} == {"ingest", "annotate"}
    assert not (out3 / "labels" / "demo_lean_elbow_20cm.parquet").exists()
    assert (out3 / "smooth" / "demo_lean_elbow_20cm.parquet").exists()


def test_cli_exit_code_and_summary(demo_run, tmp_path):
    from typer.testing import CliRunner

    from wmlabel.cli import app

    tmp, out, _, _ = demo_run
    ok = CliRunner().invoke(app, ["run", str(tmp / "p.toml")])
    assert ok.exit_code == 0, ok.output
    assert "up to date" in ok.output and "demo_lie_45deg" in ok.output
    bad = _write(
        tmp_path,
        PIPELINE.replace("{out}", str(tmp_path / "o")).replace("[stages.smooth]", "[stages.smooth]\nwindow = 3"),
    )
    res = CliRunner().invoke(app, ["run", str(bad)])
    assert res.exit_code == 1 and "unknown key 'window' in [stages.smooth]" in res.output


def test_config_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="no inputs"):
        load_pipeline(_write(tmp_path, 'name = "x"\n'))
    with pytest.raises(InputError, match="unknown key"):
        load_pipeline(_write(tmp_path, '[inputs]\npaths = ["a"]\nfoo = 1\n'))
    with pytest.raises(InputError, match="p.toml"):
        load_pipeline(_write(tmp_path, "[inputs\n"))
    cfg = load_pipeline(
        _write(
            tmp_path,
            '[inputs]\npaths = ["a"]\n[scenes]\ndefault = "flat"\n'
            '[[scenes.rules]]\nmatch = "*sit*"\nscene = "chair:seat_height_m=0.3"\n',
        )
    )
    assert cfg.scene_for("cmu_sit_01") == "chair:seat_height_m=0.3" and cfg.scene_for("walk") == "flat"


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ('colour = "red"\n[inputs]\npaths = ["a"]\n', "unknown key 'colour' in [top level]"),
        ('[inputs]\npaths = ["a"]\n[stages.retarget]\nbodies = []\n', "unknown key 'bodies' in [stages.retarget]"),
        ('[inputs]\npaths = ["a"]\n[stages.retarget]\ndampin = 0.1\n', "unknown key 'dampin' in [stages.retarget]"),
        ('[inputs]\npaths = ["a"]\n[stages.annotate]\nsupport_rule = "x"\n', "[stages.annotate]: support_rule"),
        ('[inputs]\npaths = ["a"]\n[stages]\nsmoth = {}\n', "unknown key 'smoth' in [stages]"),
        ('[inputs]\npaths = ["a"]\n[stages]\nsmooth = 3\n', "[stages.smooth] must be a table"),
        ('[inputs]\npaths = ["a"]\n[[scenes.rules]]\nmatch = "*"\nscene = "flat"\nwhen = 1\n',
         "unknown key 'when' in [scenes.rules[0]]"),
        ("inputs = 3\n", "[inputs] must be a table"),
    ],
)
def test_every_table_refuses_unknown_keys_in_one_line(tmp_path, body, expected):
    path = _write(tmp_path, body)
    with pytest.raises(InputError) as e:
        load_pipeline(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: ") and expected in msg and "\n" not in msg


def test_stage_parameters_reach_the_stage_configs(tmp_path):
    from wmlabel.pipeline.config import make_stage_config
    from wmlabel.robots import get_profile

    cfg = load_pipeline(
        _write(
            tmp_path,
            '[inputs]\npaths = ["a"]\n[stages.retarget]\nfps = 30\ndamping = 0.2\n'
            '[stages.smooth]\nma_window_samples = 5\n[stages.annotate]\nroot_contact_bodies = ["pelvis"]\n',
        )
    )
    profile = get_profile(cfg.robot)
    rt = make_stage_config("retarget", cfg.stages["retarget"], profile)
    assert rt.damping == 0.2 and rt.bodies  # the profile's body map kept, the parameter applied
    assert make_stage_config("smooth", cfg.stages["smooth"]).ma_window_samples == 5
    assert make_stage_config("annotate", cfg.stages["annotate"]).root_contact_bodies == ("pelvis",)


def test_demo_toml_is_found_and_runs_at_50_fps():
    from wmlabel.pipeline import pipelines_dir

    cfg = load_pipeline(pipelines_dir() / "demo.toml")
    assert cfg.stages["retarget"]["fps"] == 50 and {c.task for c in cfg.demo} == {"sit", "lie", "lean"}
    assert load_pipeline(pipelines_dir() / "amass-template.toml").inputs.paths


@pytest.mark.slow
def test_ray_executor_gives_the_same_labels(demo_run, tmp_path):
    pytest.importorskip("ray")
    tmp, out, _, _ = demo_run
    out_ray = tmp_path / "ray"
    cfg = load_pipeline(_write(tmp_path, PIPELINE.replace("{out}", str(out_ray))))
    summary = run_pipeline(cfg, executor="ray", workers=2, show_progress=False)
    assert not summary.failed, summary.errors
    for clip in ("demo_sit_025cm", "demo_lie_45deg", "demo_lean_elbow_20cm"):
        a, b = _labels(out, clip), _labels(out_ray, clip)
        np.testing.assert_array_equal(a.motion.dof_pos_rad, b.motion.dof_pos_rad)
        np.testing.assert_array_equal(a.motion.root_pos_m, b.motion.root_pos_m)
        np.testing.assert_array_equal(a.weightless_interval, b.weightless_interval)
        np.testing.assert_array_equal(a.joint_active, b.joint_active)
        np.testing.assert_array_equal(a.wm_target, b.wm_target)


def test_process_pool_gives_the_same_labels(demo_run, tmp_path):
    tmp, out, _, _ = demo_run
    out_pool = tmp_path / "pool"
    summary = run_pipeline(
        load_pipeline(_write(tmp_path, PIPELINE.replace("{out}", str(out_pool)))),
        executor="local",
        workers=2,
        show_progress=False,
    )
    assert not summary.failed, summary.errors and summary.workers == 2
    for clip in ("demo_sit_025cm", "demo_lean_elbow_20cm"):
        a, b = _labels(out, clip), _labels(out_pool, clip)
        np.testing.assert_array_equal(a.motion.dof_pos_rad, b.motion.dof_pos_rad)
        np.testing.assert_array_equal(a.wm_target, b.wm_target)


def _amass_tree(root: Path, good: Path) -> None:
    """An AMASS-style tree: two subjects with the same trial name, each with a shape.npz (betas, gender)."""
    for subject in ("subj00", "subj01"):
        d = root / "DS" / subject
        d.mkdir(parents=True)
        shutil.copy(good, d / "sit_poses.npz")
        np.savez(d / "shape.npz", betas=np.zeros(16), gender=np.array("neutral"))
    shutil.copy(good, root / "DS" / "subj01" / "only_poses.npz")


def test_amass_tree_runs_with_path_derived_ids_and_skips_shape_files(tmp_path):
    from wmlabel.demo import write_demo_inputs
    from wmlabel.pipeline.summary import print_summary

    ((good, _, _),) = write_demo_inputs(
        [{"task": "sit", "seat_height_m": 0.25, "duration_s": 4.0, "fps": 30.0}], tmp_path / "gen"
    )
    _amass_tree(tmp_path, good)
    text = (
        f'output = "{tmp_path / "out"}"\n[inputs]\npaths = ["{tmp_path / "DS"}"]\n'
        "[stages.retarget]\nfps = 30\n[stages.smooth]\n[stages.annotate]\n"
    )
    cfg = load_pipeline(_write(tmp_path, text))
    summary = run_pipeline(cfg, workers=1, show_progress=False)
    assert not summary.failed, summary.errors
    # colliding stems take the path below the input root; a unique stem keeps its name
    assert sorted(c.clip_id for c in summary.clips) == ["only_poses", "subj00_sit_poses", "subj01_sit_poses"]
    assert sorted(Path(s["file"]).parent.name for s in summary.skipped_inputs) == ["subj00", "subj01"]
    assert all("no motion" in s["reason"] for s in summary.skipped_inputs)
    for stage in ("retarget", "smooth", "labels"):
        assert sorted(p.stem for p in (tmp_path / "out" / stage).glob("*.parquet")) == [
            "only_poses",
            "subj00_sit_poses",
            "subj01_sit_poses",
        ]
    import io

    buf = io.StringIO()
    print_summary(summary, file=buf)
    assert "2 file(s) with no motion skipped" in buf.getvalue()
    # stable across re-runs: the same ids, every clip up to date
    again = run_pipeline(cfg, workers=1, show_progress=False)
    assert sorted(c.clip_id for c in again.clips) == ["only_poses", "subj00_sit_poses", "subj01_sit_poses"]
    assert all(set(c.status.values()) == {"skipped"} for c in again.clips)
