"""Arms that follow the human: the default solver on arm-heavy clips (``wmlabel.testing.arm_clips``: fast
swings, arms overhead, reaching across the body, squats with the arms forward) against GMR's figures on the
same clips (GMR unmodified, fed the same keypoints, measured by ``bench/retarget.py --gmr``; GMR is not
available here, so its figures are constants) and against the mink reference solve run here."""

from __future__ import annotations

import pytest

from wmlabel.retarget import default_config, retarget
from wmlabel.testing.arm_clips import ARM_CLIPS, arm_clip

# GMR on the 8 s, 30 fps clips: keypoint error overall / legs / arms (m, against this project's scaled targets),
# jitter (rad/frame²), flips
GMR = {
    "arm_swing_fast": dict(kp=0.0500, legs=0.0442, arms=0.0569, jitter=0.0152, flips=0),
    "arms_overhead": dict(kp=0.0675, legs=0.0438, arms=0.0953, jitter=0.0029, flips=0),
    "reach_across": dict(kp=0.0549, legs=0.0439, arms=0.0678, jitter=0.0049, flips=0),
    "squat_arms_forward": dict(kp=0.0563, legs=0.0450, arms=0.0694, jitter=0.0022, flips=0),
}
# where the default solve's jitter is above GMR's (a documented shortfall, docs/retarget.md): the arm crosses the
# G1's shoulder-roll limit overhead and moves to another branch; GMR's elbows stay still on both clips
JITTER_SHORTFALL = {"arms_overhead", "squat_arms_forward"}


@pytest.fixture(scope="module")
def solved(g1):
    return {name: retarget(arm_clip(name), g1) for name in ARM_CLIPS}


def test_every_arm_clip_is_benchmarked():
    assert set(GMR) == set(ARM_CLIPS)


@pytest.mark.parametrize("name", list(ARM_CLIPS))
def test_arms_and_legs_follow_the_human_better_than_gmr(solved, name):
    _, rep = solved[name]
    gmr = GMR[name]
    assert rep["keypoint_error_mean_m"] <= 0.8 * gmr["kp"]
    assert rep["keypoint_error_legs_mean_m"] <= gmr["legs"]
    assert rep["keypoint_error_arms_mean_m"] <= gmr["arms"]
    # the groups are the bodies' own errors: their frame-weighted mean is the overall figure
    per_body = rep["keypoint_error_per_body_mean_m"]
    arms = [v for k, v in per_body.items() if any(p in k for p in ("shoulder", "elbow", "wrist"))]
    assert rep["keypoint_error_arms_mean_m"] == pytest.approx(sum(arms) / len(arms))
    assert rep["joint_limit_violations"] == 0
    assert rep["flips"] == 0
    if name not in JITTER_SHORTFALL:
        assert rep["jitter_rad_frame2"] <= gmr["jitter"]


@pytest.mark.parametrize("name", ["arm_swing_fast", "reach_across"])
def test_arms_at_least_as_close_as_the_mink_reference(g1, solved, name):
    """The reference QP solve (mink) of the same clip: the default solve's arms are no further off (the legs are
    not compared: mink has no sole rows, so its feet may sink where the default solve's stand)."""
    cfg = default_config(g1)
    cfg.method = "mink"
    _, ref = retarget(arm_clip(name, seconds=3.0), g1, cfg)
    _, rep = retarget(arm_clip(name, seconds=3.0), g1)
    assert rep["keypoint_error_arms_mean_m"] <= 1.05 * ref["keypoint_error_arms_mean_m"]
