"""The retarget on the three shared samples, at the source rate, with the default solver, against GMR's
figures (GMR unmodified, fed the keypoints ``wmlabel ingest`` produces, one core, source rate) and the
human's own figures from the ingested keypoints; and the same bars on inputs perturbed here (toe
glitches, keypoint noise), which no tuning has seen. Skips where ``../shared/data`` is absent."""

from __future__ import annotations

import numpy as np
import pytest

from wmlabel.motion import HumanMotion
from wmlabel.retarget import retarget
from wmlabel.retarget.metrics import human_figures

# GMR's figures: keypoint err (m), jitter (rad/frame²), flips, ankle skate L / R (m/s), root speed max (m/s);
# keypoint error per body group, legs (pelvis, hips, knees, ankles) / arms (shoulders, elbows, wrists), m, measured
# by ``bench/retarget.py --gmr`` against this project's scaled targets (docs/retarget.md)
GMR = {
    "amass_dmpl_sample.npz": dict(
        kp=0.068, legs=0.0454, arms=0.0814, jitter=0.0141, flips=10, skate=(0.101, 0.142), root=2.93
    ),
    "cmu_131_01.bvh": dict(kp=0.180, legs=0.1366, arms=0.3731, jitter=0.0048, flips=1, skate=(0.278, 0.215), root=3.15),
    "gvhmr_tennis_hmr4d_results.pt": dict(
        kp=0.064, legs=0.0353, arms=0.0616, jitter=0.0153, flips=6, skate=(0.109, 0.045), root=1.08
    ),
}


@pytest.fixture(scope="module")
def samples():
    from conftest import shared_file

    from wmlabel.ingest import read_source

    return {name: read_source(shared_file(name))[0] for name in GMR}


def _check_done_when(rep: dict, human, gmr: dict) -> None:
    hf = human_figures(human)
    assert rep["keypoint_error_mean_m"] <= 0.8 * gmr["kp"]
    assert rep["keypoint_error_legs_mean_m"] <= gmr["legs"]
    assert rep["keypoint_error_arms_mean_m"] <= gmr["arms"]
    assert rep["jitter_rad_frame2"] <= gmr["jitter"]
    assert rep["flips"] <= gmr["flips"]
    for k, side in enumerate(("left", "right")):
        assert rep["ankle_skate_m_s"][side] <= max(hf["ankle_skate_m_s"][side], gmr["skate"][k]), side
    assert rep["root_speed_max_m_s"] <= max(gmr["root"], hf["pelvis_speed_max_m_s"])
    assert rep["joint_limit_violations"] == 0
    assert rep["sole_under_floor_1cm_frac"] <= 0.01


@pytest.mark.parametrize("name", list(GMR))
def test_default_solver_beats_gmr_on_the_samples(g1, samples, name):
    human = samples[name]
    motion, rep = retarget(human, g1)
    assert motion.fps == human.fps  # the source rate
    _check_done_when(rep, human, GMR[name])
    # the human's figures in the report are the ingested keypoints' own
    hf = human_figures(human)
    assert rep["human_pelvis_speed_max_m_s"] == pytest.approx(hf["pelvis_speed_max_m_s"])


def _perturbed(human: HumanMotion, kind: str, seed: int = 0) -> HumanMotion:
    """Toe keypoints thrown 8 cm off for two frames at six places per foot, or 5 mm noise on every keypoint."""
    rng = np.random.default_rng(seed)
    P = human.joint_pos_m.copy()
    names = human.joint_names
    if kind == "toe":
        for t in rng.choice(np.arange(5, len(P) - 5), 6, replace=False):
            for side in ("left", "right"):
                P[t : t + 2, names.index(f"{side}_foot")] += rng.normal(scale=0.08, size=3)
    else:
        P += rng.normal(scale=0.005, size=P.shape)
    return HumanMotion(
        f"{human.clip_id}_{kind}",
        human.fps,
        list(names),
        list(human.joint_parents),
        P,
        human.joint_quat_wxyz,
        human.subject_height_m,
        human.metadata,
    )


@pytest.mark.parametrize("name", list(GMR))
def test_toe_glitches_make_no_flips_or_root_spikes(g1, samples, name):
    """A toe keypoint that jumps for two frames must not turn the foot target, the leg or the pelvis."""
    clean = samples[name]
    _, rep = retarget(_perturbed(clean, "toe"), g1)
    _check_done_when(rep, clean, GMR[name])


@pytest.mark.parametrize("name", ["amass_dmpl_sample.npz", "cmu_131_01.bvh"])
def test_keypoint_noise_makes_no_flips_or_root_spikes(g1, samples, name):
    """5 mm of white noise on every keypoint of a 120 fps clip: still GMR's smoothness, no flip, no spike."""
    clean = samples[name]
    _, rep = retarget(_perturbed(clean, "noise"), g1)
    _check_done_when(rep, clean, GMR[name])


def test_keypoint_noise_at_30_fps_makes_no_flips(g1, samples):
    """The noisier 30 fps video clip with 5 mm more noise: no flip and no root spike (its jitter rises
    with the noise, which a per-frame solve cannot remove without blurring the motion)."""
    clean = samples["gvhmr_tennis_hmr4d_results.pt"]
    _, rep = retarget(_perturbed(clean, "noise"), g1)
    hf = human_figures(clean)
    assert rep["flips"] <= GMR["gvhmr_tennis_hmr4d_results.pt"]["flips"]
    assert rep["root_speed_max_m_s"] <= max(GMR["gvhmr_tennis_hmr4d_results.pt"]["root"], hf["pelvis_speed_max_m_s"])
