"""WM input windows, the ±Δt interval augmentation, resampling to 50 Hz timesteps and the split."""

from __future__ import annotations

import numpy as np
import pytest

from wmtrain import data as wdata
from wmtrain import windows as ww


def _ramp(T: int, K: int) -> np.ndarray:
    """q[t, j] = t + j/100: a frame's index can be read back from its values."""
    return (np.arange(T)[:, None] + np.arange(K)[None, :] / 100.0).astype(np.float32)


def test_input_is_230_dims_for_the_23_dof_profile(g1, g1_29):
    spec = ww.WindowSpec()
    assert spec.window_frames == 10
    assert spec.input_dim(g1.num_dof) == 230
    x = ww.build_inputs(np.zeros((37, g1.num_dof)), spec)
    assert x.shape == (37, 230) and x.dtype == np.float32
    assert ww.build_inputs(np.zeros((5, g1_29.num_dof)), spec).shape == (5, 290)


def test_window_frames_and_edge_repetition():
    T, K = 30, 3
    spec = ww.WindowSpec(history_frames=4, future_frames=5)
    x = ww.build_inputs(_ramp(T, K), spec).reshape(T, 10, K)
    frames = np.rint(x[:, :, 0]).astype(int)
    # joints stay in profile order inside each frame
    np.testing.assert_allclose(x[10, 4], [10.0, 10.01, 10.02], atol=1e-5)
    assert frames[10].tolist() == [6, 7, 8, 9, 10, 10, 11, 12, 13, 14]
    assert frames[0].tolist() == [0] * 5 + [0, 1, 2, 3, 4]  # the first frame repeated before the clip
    assert frames[T - 1].tolist() == [25, 26, 27, 28, 29] + [29] * 5  # the last one after it
    assert frames[T - 3].tolist()[5:] == [27, 28, 29, 29, 29]


def test_future_offset_moves_only_the_future_frames():
    T, K = 40, 2
    spec = ww.WindowSpec()
    offsets = np.full(T, -3)
    offsets[20] = 4
    x = ww.build_inputs(_ramp(T, K), spec, offsets).reshape(T, 10, K)
    frames = np.rint(x[:, :, 0]).astype(int)
    assert frames[20].tolist() == [16, 17, 18, 19, 20, 24, 25, 26, 27, 28]
    assert frames[15].tolist() == [11, 12, 13, 14, 15, 12, 13, 14, 15, 16]


@pytest.mark.parametrize("per", ["step", "clip"])
def test_sampled_offsets_stay_within_max(per):
    rng = np.random.default_rng(1)
    d = np.concatenate([ww.sample_offsets(200, 5, rng, per) for _ in range(50)])
    assert d.min() == -5 and d.max() == 5  # the whole range -t̃..t̃ is drawn, nothing beyond
    one = ww.sample_offsets(50, 5, rng, per)
    assert (len(set(one.tolist())) == 1) == (per == "clip")
    assert not ww.sample_offsets(10, 0, rng).any()


def _interval_clip(T=200, a=80, b=139, K=6):
    """Interval [a, b]; joints 0-1 weightless throughout, joint 2 also in its second half."""
    target = np.ones((T, K), np.float32)
    interval = np.zeros(T, bool)
    interval[a : b + 1] = True
    target[a : b + 1, :2] = 0.0
    target[(a + b) // 2 : b + 1, 2] = 0.0
    return target, interval


def test_interval_shift_stays_within_delta_t_and_keeps_the_weightless_set():
    target, interval = _interval_clip()
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(200):
        s, e = ww.sample_interval_shift(20, rng)
        assert -20 <= s <= 20 and -20 <= e <= 20
        seen.update((s, e))
        new, new_int = ww.shift_interval_targets(target, interval, s, e)
        ((na, nb),) = ww.interval_segments(new_int)
        assert (na - 80, nb - 139) == (s, e)
        assert na - 80 in range(-20, 21) and nb - 139 in range(-20, 21)
        # frames outside the new interval are all active; inside, the weightless joints are the old ones
        assert (new[~new_int] == 1).all()
        relaxed = (new[new_int] < 0.5).any(axis=0)
        assert relaxed.tolist() == [True, True, True, False, False, False]
        assert (new[new_int][:, :2] == 0).all()
        # the set of the interval's first frame extends backwards, that of its last frame forwards
        assert new[na, 2] == (1.0 if na < 109 else 0.0)
        assert new[nb, 2] == 0.0
    assert min(seen) == -20 and max(seen) == 20


def test_interval_shift_shrinks_and_never_vanishes():
    target, interval = _interval_clip(T=100, a=40, b=49)
    new, new_int = ww.shift_interval_targets(target, interval, 8, -8)
    assert ww.interval_segments(new_int) == [(44, 44)]
    assert new[44, :2].tolist() == [0, 0] and (new[np.arange(100) != 44] == 1).all()
    new, new_int = ww.shift_interval_targets(target, interval, -60, 80)  # clamped to the clip
    assert ww.interval_segments(new_int) == [(0, 99)]


def test_interval_segments_are_inclusive_runs_of_true():
    from wmlabel.geometry import runs_of_true

    mask = np.array([1, 1, 0, 0, 1, 0, 1, 1, 1], bool)  # runs touching both clip ends and a one-frame run
    assert ww.interval_segments(mask) == [(0, 1), (4, 4), (6, 8)]
    assert [(a, b + 1) for a, b in ww.interval_segments(mask)] == runs_of_true(mask)
    assert ww.interval_segments(np.zeros(5, bool)) == [] and ww.interval_segments(np.ones(5, bool)) == [(0, 4)]


def test_no_interval_means_no_change():
    target = np.ones((50, 4), np.float32)
    new, new_int = ww.shift_interval_targets(target, np.zeros(50, bool), 5, -5)
    assert (new == 1).all() and not new_int.any()


def test_120fps_clip_is_resampled_to_50hz_timesteps(g1):
    from wmtrain.testing.synthetic import synthetic_sit_labels

    lab = synthetic_sit_labels(g1, "fast", num_frames=481, fps=120.0, seed=4)  # 4.0 s
    clip = wdata.clip_from_labels(lab)
    assert clip.fps == 50.0 and clip.source_fps == 120.0 and clip.source_num_frames == 481
    assert clip.num_frames == 201  # 4 s at 50 Hz, both ends included
    # the interval lasts as long in seconds (to one frame of either rate)
    dur_src = lab.weightless_interval.sum() / 120.0
    dur_new = clip.weightless_interval.sum() / 50.0
    assert abs(dur_src - dur_new) <= 1 / 50 + 1 / 120
    # joint angles are interpolated in time, not re-indexed
    t = np.arange(201) / 50.0
    src_t = np.arange(481) / 120.0
    np.testing.assert_allclose(clip.q_rad[:, 3], np.interp(t, src_t, lab.motion.dof_pos_rad[:, 3]), atol=1e-6)
    assert set(np.unique(clip.wm_target)) <= {0.0, 1.0}


def test_split_is_seeded_disjoint_and_complete():
    ids = [f"c{i:02d}" for i in range(10)]
    tr, va = wdata.split_clips(ids, 0.2, seed=3)
    assert len(va) == 2 and sorted(tr + va) == ids and not set(tr) & set(va)
    assert wdata.split_clips(list(reversed(ids)), 0.2, seed=3) == (tr, va)
    assert any(wdata.split_clips(ids, 0.2, seed=s)[1] != va for s in range(4, 10))
    assert wdata.split_clips(["a", "b"], 0.1, 0)[1] != []  # at least one validation clip
    assert wdata.split_clips(["a"], 0.2, 0) == (["a"], [])


def test_dataset_reads_only_labels_and_reports_bad_files(tmp_path, g1):
    from wmtrain.testing.synthetic import write_synthetic_dataset

    write_synthetic_dataset(tmp_path, g1, num_clips=2, num_frames=60)
    from tests.conftest import standing_motion
    from wmlabel.motion import save_robot_motion

    save_robot_motion(standing_motion(g1, 30, clip_id="motion_only"), tmp_path / "motion_only.parquet")
    (tmp_path / "broken.parquet").write_bytes(b"not parquet")
    ds = wdata.load_dataset(tmp_path)
    assert [c.clip_id for c in ds.clips] == ["sit_000", "sit_001"]
    assert len(ds.errors) == 1 and "broken.parquet" in ds.errors[0]
    assert ds.joint_names == list(g1.joint_names)
    mean, std = wdata.joint_statistics(ds.clips)
    assert mean.shape == (23,) and (std >= 1e-2).all()


def test_split_stratified_by_group():
    groups = {f"sit_{i}": "chair" for i in range(3)} | {f"lie_{i}": "bed" for i in range(3)} | {"lean_0": "wall"}
    tr, va = wdata.split_clips(list(groups), 0.2, 0, groups)
    assert sorted(tr + va) == sorted(groups) and not set(tr) & set(va)
    # one validation clip from every group of two or more; the single wall clip trains
    assert sorted(groups[c] for c in va) == ["bed", "chair"] and "lean_0" in tr
    assert wdata.split_clips(list(groups), 0.2, 0, groups) == (tr, va)
    # one clip per group: no group can spare one, so the plain split is used
    single = {"a": "chair", "b": "bed", "c": "wall"}
    assert wdata.split_clips(list(single), 0.2, 0, single) == wdata.split_clips(list(single), 0.2, 0)
