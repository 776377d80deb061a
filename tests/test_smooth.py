"""wmlabel.smooth on synthetic signals with known content, and the `wmlabel smooth` command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import standing_motion
from typer.testing import CliRunner

from wmlabel import dataset as wds
from wmlabel import rotations as rot
from wmlabel.errors import InputError
from wmlabel.motion import finite_difference, load_robot_motion, save_robot_motion
from wmlabel.smooth import SmoothConfig, causal_moving_average, jitter, smooth

FPS = 50.0
KNEE = 3  # left_knee: range wide enough for the test signals


def _with_dof(profile, dof, fps=FPS, clip_id="clip", root_pos=None, root_quat=None):
    m = standing_motion(profile, len(dof), fps, clip_id)
    return m.replace(
        dof_pos_rad=dof,
        dof_vel_rad_s=None,
        root_pos_m=m.root_pos_m if root_pos is None else root_pos,
        root_quat_wxyz=m.root_quat_wxyz if root_quat is None else root_quat,
    )


def _amplitude(signal, t, freq):
    """Least-squares amplitude of a sinusoid of ``freq`` Hz in ``signal``."""
    X = np.stack([np.sin(2 * np.pi * freq * t), np.cos(2 * np.pi * freq * t), np.ones_like(t)], axis=1)
    c, *_ = np.linalg.lstsq(X, signal, rcond=None)
    return float(np.hypot(c[0], c[1]))


def test_jitter_reduced_and_slow_motion_kept(g1):
    T = 600
    t = np.arange(T) / FPS
    rng = np.random.default_rng(1)
    base = np.tile(g1.default_pose_rad, (T, 1))
    A = 0.4
    clean = base.copy()
    clean[:, KNEE] += A * np.sin(2 * np.pi * 0.5 * t)  # the motion to keep
    noise = 0.01 * rng.standard_normal(base.shape) + 0.01 * np.sin(
        2 * np.pi * 11.0 * t[:, None] + rng.uniform(0, 6, base.shape[1])
    )
    root = np.tile([0.0, 0.0, 0.76], (T, 1)) + 0.005 * rng.standard_normal((T, 3))

    noisy = _with_dof(g1, clean + noise, root_pos=root)
    out, rep = smooth(noisy, g1)
    assert rep["jitter_before_rad_per_frame2"] == pytest.approx(jitter(noisy.dof_pos_rad))
    assert rep["jitter_after_rad_per_frame2"] == pytest.approx(jitter(out.dof_pos_rad))
    assert jitter(out.dof_pos_rad) * 5 <= jitter(noisy.dof_pos_rad)
    assert jitter(out.root_pos_m) * 5 <= jitter(root)  # root position filtered per axis too

    # The 0.5 Hz motion keeps its amplitude within 2 % (away from the clip's held ends) ...
    inner = slice(50, T - 50)
    clean_out, _ = smooth(_with_dof(g1, clean), g1)
    assert _amplitude(clean_out.dof_pos_rad[inner, KNEE], t[inner], 0.5) == pytest.approx(A, rel=0.02)
    assert np.max(np.abs(clean_out.dof_pos_rad[inner, KNEE] - clean[inner, KNEE])) < 0.02 * A
    # ... also under the noise, and without phase shift (compensated lag).
    assert _amplitude(out.dof_pos_rad[inner, KNEE], t[inner], 0.5) == pytest.approx(A, rel=0.02)
    # The input is not modified (pure function) and velocities follow the smoothed positions.
    np.testing.assert_array_equal(noisy.dof_pos_rad, clean + noise)
    np.testing.assert_allclose(out.dof_vel_rad_s, finite_difference(out.dof_pos_rad, FPS))


@pytest.mark.parametrize("paper_order", [False, True])
def test_isolated_spikes_removed(g1, paper_order):
    T = 400
    t = np.arange(T) / FPS
    clean = np.tile(g1.default_pose_rad, (T, 1))
    clean[:, KNEE] += 0.3 * np.sin(2 * np.pi * 0.3 * t)
    spiky = clean.copy()
    spikes = [60, 121, 200, 263, 331]  # both parities: the spike falls on either frame of a block
    spiky[spikes, KNEE] += 0.5
    spiky[spikes, 0] -= 0.4
    root = np.tile([0.0, 0.0, 0.76], (T, 1))
    root_spiky = root.copy()
    root_spiky[spikes, 2] += 0.2
    spike_q = rot.quat_from_rotvec(np.array([0.0, 0.6, 0.0]))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    quat[spikes] = spike_q

    cfg = SmoothConfig(median_first=not paper_order)
    out, _ = smooth(_with_dof(g1, spiky, root_pos=root_spiky, root_quat=quat), g1, cfg)
    ref, _ = smooth(_with_dof(g1, clean), g1, cfg)
    residual = np.max(np.abs(out.dof_pos_rad - ref.dof_pos_rad))
    angle = 2 * np.arccos(np.clip(np.abs(out.root_quat_wxyz[:, 0]), 0, 1))
    if paper_order:
        # The paper's order (average, then median) leaves each spike as a plateau: documented, kept as an option.
        assert residual > 0.05
    else:
        # Under 5 % of the spike height is left: on a slope the median substitutes a neighbouring
        # sample (here 0.57 rad/s x 0.04 s), on flat parts the spike vanishes entirely.
        assert residual < 0.05 * 0.5
        assert np.max(np.abs(out.root_pos_m[:, 2] - 0.76)) < 0.002
        assert np.max(angle) < 0.006


def test_quaternion_crossing_hemisphere_stays_continuous(g1):
    T = 300
    t = np.arange(T) / FPS
    yaw = np.linspace(0.0, 3.2 * np.pi, T)  # crosses w = 0 (yaw = pi) and comes back round
    rv = np.stack([0.1 * np.sin(2 * np.pi * 0.4 * t), np.zeros(T), yaw], axis=1)
    clean = rot.quat_continuous(rot.quat_from_rotvec(rv))
    flipped = clean.copy()
    flipped[::7] *= -1.0  # same rotations, other hemisphere every 7th frame
    flipped[150:] *= -1.0
    m = _with_dof(g1, np.tile(g1.default_pose_rad, (T, 1)), root_quat=flipped)
    out, rep = smooth(m, g1)
    q = out.root_quat_wxyz
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    step_dots = np.sum(q[1:] * q[:-1], axis=1)
    assert np.all(step_dots > 0.99)  # no sign flips, no jumps
    rel = rot.quat_mul(rot.quat_conj(clean), q)
    err = 2 * np.arctan2(np.linalg.norm(rel[:, 1:], axis=1), np.abs(rel[:, 0]))
    inner = slice(10, T - 10)
    assert np.max(err[inner]) < 0.01  # it follows the rotation (yaw rate 0.0336 rad/frame)
    assert rep["max_dev_root_rot_rad"] == pytest.approx(np.max(err), abs=1e-9)


@pytest.mark.parametrize("window", [3, 4, 5])
@pytest.mark.parametrize("step_frame", [150, 151])
def test_step_timing_preserved_with_compensation(g1, step_frame, window):
    T = 300
    dof = np.tile(g1.default_pose_rad, (T, 1))
    dof[step_frame:, KNEE] += 0.5
    m = _with_dof(g1, dof)

    def crossing(x):  # first (fractional) frame at which the knee passes half the step
        y = x[:, KNEE] - g1.default_pose_rad[KNEE] - 0.25
        i = int(np.argmax(y > 0))
        return i - 1 + (-y[i - 1]) / (y[i] - y[i - 1])

    original = crossing(dof)
    on, rep_on = smooth(m, g1, SmoothConfig(ma_window_samples=window))
    assert abs(crossing(on.dof_pos_rad) - original) <= 1.0
    off, rep_off = smooth(m, g1, SmoothConfig(ma_window_samples=window, lag_compensation=False))
    lag = (window - 1) / 2 * 2  # (w - 1) / 2 samples x factor 2
    assert rep_off["lag_frames"] == rep_on["lag_frames"] == lag
    assert rep_off["lag_s"] == pytest.approx(lag / FPS)
    assert not rep_off["lag_compensated"] and rep_on["residual_lag_frames"] == 0.0
    # without compensation the step comes late by the reported lag
    assert abs(crossing(off.dof_pos_rad) - original - rep_off["lag_frames"]) <= 1.0


def test_causal_moving_average_is_causal():
    x = np.zeros((20, 1))
    x[10] = 1.0
    y = causal_moving_average(x, 4)
    assert np.all(y[:10] == 0) and np.allclose(y[10:14, 0], 0.25) and np.all(y[14:] == 0)


def test_joint_limits_hold(g1):
    T = 200
    lo, hi = g1.joint_limits_rad[KNEE]
    rng = np.random.default_rng(3)
    dof = np.tile(g1.default_pose_rad, (T, 1))
    dof[:, KNEE] = hi - 0.002 + 0.02 * rng.standard_normal(T)  # noise straddles the upper limit
    dof[:, KNEE] = np.minimum(dof[:, KNEE], hi)  # the input itself respects the limit
    dof[:100, 0] = g1.joint_limits_rad[0, 0]  # a joint sitting on its lower limit, then a jump
    dof[100:, 0] = g1.joint_limits_rad[0, 1]
    out, rep = smooth(
        _with_dof(g1, dof),
        g1,
        SmoothConfig(ma_window_samples=1, median_window_samples=1, downsample_factor=3, target_fps=None),
    )
    limits = g1.joint_limits_rad
    assert np.all(out.dof_pos_rad >= limits[:, 0]) and np.all(out.dof_pos_rad <= limits[:, 1])
    out2, rep2 = smooth(_with_dof(g1, dof), g1)
    assert np.all(out2.dof_pos_rad >= limits[:, 0]) and np.all(out2.dof_pos_rad <= limits[:, 1])
    np.testing.assert_allclose(out2.dof_vel_rad_s, finite_difference(out2.dof_pos_rad, FPS))


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"downsample_factor": 0, "target_fps": None}, "factor"),
        ({"downsample_factor": 1.5}, "factor"),
        ({"median_window_samples": 4}, "odd"),
        ({"ma_window_samples": 0}, "window"),
        ({"target_fps": -5.0}, "target rate"),
        ({"target_fps": None}, "factor or a target rate"),
        ({"downsample_method": "skip"}, "method"),
    ],
)
def test_bad_parameters_refused_when_the_config_is_made(kwargs, needle):
    with pytest.raises(InputError, match=needle):
        SmoothConfig(**kwargs)


@pytest.mark.parametrize("kwargs", [{"ma_window_samples": 9}, {"median_window_samples": 11}])
def test_window_longer_than_the_clip(g1, kwargs):
    with pytest.raises(InputError, match=r"longer than the clip \(16 frames = 8 samples after downsampling by 2\)"):
        smooth(standing_motion(g1, 16, FPS), g1, SmoothConfig(**kwargs))


def test_metadata_records_the_stage_and_input_is_untouched(g1):
    m = standing_motion(g1, 60, FPS)
    before = json.dumps(m.metadata, sort_keys=True)
    out, rep = smooth(m, g1, SmoothConfig(ma_window_samples=5))
    assert json.dumps(m.metadata, sort_keys=True) == before
    assert out.metadata["stage_history"][-1]["stage"] == "smooth"
    assert out.metadata["params"] == SmoothConfig(ma_window_samples=5).to_dict()
    assert out.metadata["smooth"]["lag_frames"] == rep["lag_frames"] == 4.0
    assert out.metadata["source"] == m.full_metadata()["source"]


def test_target_fps_picks_the_nearest_integer_factor(g1):
    cfg = SmoothConfig(target_fps=25.0)
    assert (
        cfg.factor_for(50.0) == 2
        and cfg.factor_for(120.0) == 5
        and cfg.factor_for(30.0) == 1
        and cfg.factor_for(10.0) == 1
    )
    _, rep = smooth(standing_motion(g1, 120, 120.0), g1, cfg)
    assert rep["downsample_factor"] == 5 and rep["downsampled_fps"] == pytest.approx(24.0)


# ------------------------------------------------------------------------------- CLI


def _cli(*args):
    from wmlabel.cli import app

    return CliRunner().invoke(app, ["smooth", *map(str, args)])


def _noisy_file(g1, path_dir, clip_id, T=120):
    rng = np.random.default_rng(hash(clip_id) % 1000)
    m = standing_motion(g1, T, FPS, clip_id)
    m = m.replace(dof_pos_rad=m.dof_pos_rad + 0.01 * rng.standard_normal(m.dof_pos_rad.shape), dof_vel_rad_s=None)
    return save_robot_motion(m, wds.clip_path(path_dir, clip_id))


def test_cli_writes_smoothed_motion_and_reports(g1, tmp_path):
    src = tmp_path / "retarget"
    _noisy_file(g1, src, "a")
    _noisy_file(g1, src, "b")
    out = tmp_path / "smooth"
    res = _cli(src, "--out", out, "--window", 5)
    assert res.exit_code == 0, res.output
    assert "jitter" in res.output and "a" in res.output
    for clip in ("a", "b"):
        before = load_robot_motion(src / f"{clip}.parquet")
        after = load_robot_motion(out / f"{clip}.parquet")
        md = wds.read_metadata(out / f"{clip}.parquet")
        assert md["stage_history"][-1]["stage"] == "smooth"
        assert md["params"]["ma_window_samples"] == 5 and md["params"]["lag_compensation"] is True
        assert md["smooth"]["lag_frames"] == 4.0
        report = json.loads((out / "_reports" / f"{clip}.smooth.json").read_text())
        assert report["jitter_after_rad_per_frame2"] < report["jitter_before_rad_per_frame2"] / 5
        assert jitter(after.dof_pos_rad) < jitter(before.dof_pos_rad) / 5
        assert report["input"]["file"].endswith(f"{clip}.parquet")
    # the output is a valid dataset: the report side files are not picked up
    assert wds.open_dataset(out, "robot_motion").count_rows() == 240


def test_cli_bad_parameters_write_nothing(g1, tmp_path):
    src = tmp_path / "in"
    _noisy_file(g1, src, "short", T=10)
    out = tmp_path / "out"
    for args in (["--median", 4], ["--factor", 0], ["--factor", 2, "--target-fps", 25], ["--window", 9]):
        res = _cli(src, "--out", out, *args)
        assert res.exit_code == 1
        assert "error:" in res.output
        assert not out.exists() or not any(out.rglob("*"))


def test_cli_refuses_labels_and_keeps_going(g1, tmp_path):
    src = tmp_path / "in"
    _noisy_file(g1, src, "good")
    table, md = wds.read_table(src / "good.parquet")
    # a file that claims to be labels: refused by the pre-pass without reading its columns
    import pyarrow.parquet as pq

    fake = dict(md, schema="labels")
    pq.write_table(table.replace_schema_metadata({wds.METADATA_KEY: json.dumps(fake).encode()}), src / "lab.parquet")
    out = tmp_path / "out"
    res = _cli(src, "--out", out)
    assert res.exit_code == 1
    assert "labels file" in res.output and "annotate again" in res.output
    assert (out / "good.parquet").is_file() and not (out / "lab.parquet").exists()


def test_cli_refuses_to_overwrite_its_input(g1, tmp_path):
    _noisy_file(g1, tmp_path, "x")
    res = _cli(tmp_path / "x.parquet", "--out", tmp_path)
    assert res.exit_code == 1 and "overwrite the input" in res.output
