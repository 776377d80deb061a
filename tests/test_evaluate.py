from __future__ import annotations

import math

import numpy as np
import pytest

from wmtrain.env.angles import quat_angle_rad
from wmtrain.evaluate import Rollout, SuccessCriteria, success, tracking_errors


def _rollout(T=100, K=3, B=2, dt=0.02, contacts=None, fell=False, kinds=None):
    z = np.zeros
    q = np.tile([1.0, 0, 0, 0], (T, 1))
    return Rollout(
        dt_s=dt,
        root_pos_m=z((T, 3)),
        root_quat_wxyz=q.copy(),
        root_lin_vel_m_s=z((T, 3)),
        dof_pos_rad=z((T, K)),
        dof_vel_rad_s=z((T, K)),
        body_pos_m=z((T, B, 3)),
        ref_root_pos_m=z((T, 3)),
        ref_root_quat_wxyz=q.copy(),
        ref_root_lin_vel_m_s=z((T, 3)),
        ref_dof_pos_rad=z((T, K)),
        ref_dof_vel_rad_s=z((T, K)),
        ref_body_pos_m=z((T, B, 3)),
        contacts=contacts or [set() for _ in range(T)],
        fell=fell,
        info={"scene_kinds": kinds or {"seat": "chair", "bed_seat": "bed", "bed_back": "bed", "wall": "wall"}},
    )


def test_tracking_metrics_against_hand_computation():
    r = _rollout(T=2, K=2, B=2)
    r.body_pos_m[0, 0] = [3.0, 4.0, 0.0]  # error 5 at one of 4 body-steps
    r.dof_pos_rad[:, 0] = 0.4  # |e| = 0.4 on half the joint-steps
    r.dof_vel_rad_s[1, 1] = -2.0
    r.root_pos_m[1] = [0.0, 0.0, 0.3]
    r.root_quat_wxyz[0] = [math.cos(0.25), 0.0, 0.0, math.sin(0.25)]  # 0.5 rad about z
    r.root_lin_vel_m_s[:, 0] = 1.0
    e = tracking_errors(r)
    assert e.E_mpjpe == pytest.approx(5.0 / 4)
    assert e.E_mpjae == pytest.approx(0.4 * 2 / 4)
    assert e.E_mpjve == pytest.approx(2.0 / 4)
    assert e.E_root_p == pytest.approx(0.15)
    assert e.E_root_r == pytest.approx(0.25)
    assert e.E_root_v == pytest.approx(1.0)


def test_quat_angle_is_sign_invariant():
    q = np.array([math.cos(0.3), math.sin(0.3), 0, 0])
    assert quat_angle_rad(q, np.array([1.0, 0, 0, 0])) == pytest.approx(0.6)
    assert quat_angle_rad(-q, np.array([1.0, 0, 0, 0])) == pytest.approx(0.6)


def test_sit_success_and_failures():
    T = 100
    seated = [{("pelvis", "seat"), ("left_ankle_roll_link", "ground")} for _ in range(T)]
    ok, d = success("sit", _rollout(T, contacts=seated))
    assert ok and d["pelvis_chair_fraction"] == 1.0
    # fake-sit: posture right but no chair contact
    ok, d = success("sit", _rollout(T, contacts=[{("left_ankle_roll_link", "ground")}] * T))
    assert not ok and d["pelvis_chair_fraction"] == 0.0
    # fell onto the ground
    ok, d = success("sit", _rollout(T, contacts=seated[:-1] + [{("pelvis", "seat"), ("torso_link", "ground")}]))
    assert not ok and d["fell"]
    # wrong posture: pelvis 0.3 m above the reference
    r = _rollout(T, contacts=seated)
    r.root_pos_m[:, 2] = 0.3
    assert not success("sit", r)[0]
    # tilted torso (60°)
    r = _rollout(T, contacts=seated)
    r.root_quat_wxyz[:] = [math.cos(math.pi / 6), math.sin(math.pi / 6), 0, 0]
    assert not success("sit", r)[0]


def test_lie_jitter_threshold():
    T = 100
    lying = [{("torso_link", "bed_back"), ("pelvis", "bed_seat")} for _ in range(T)]
    r = _rollout(T, contacts=lying)
    assert success("lie", r)[0]
    t = np.arange(T) * r.dt_s
    r.dof_vel_rad_s[:] = (0.9 * np.sin(2 * np.pi * 8 * t))[:, None]  # RMS ≈ 0.64 rad/s oscillation
    ok, d = success("lie", r)
    assert not ok and d["joint_vel_rms_rad_s"] == pytest.approx(0.9 / math.sqrt(2), rel=0.05)
    # the threshold is the documented criterion: a looser one accepts it
    assert success("lie", r, SuccessCriteria(jitter_rms_max_rad_s=1.0))[0]


def test_lean_hold():
    T = 100
    base = [set() for _ in range(20)] + [
        {("left_elbow_link", "wall"), ("left_ankle_roll_link", "ground")} for _ in range(80)
    ]
    ok, d = success("lean-elbow", _rollout(T, contacts=base))
    assert ok and d["first_contact_step"] == 20 and d["lean_hold_fraction"] == 1.0
    lost = base[:60] + [{("left_ankle_roll_link", "ground")}] * 40  # contact lost for half the hold
    ok, d = success("lean-elbow", _rollout(T, contacts=lost))
    assert not ok and d["lean_hold_fraction"] == pytest.approx(0.5)
    # a shoulder lean is not an elbow lean
    assert not success("lean-shoulder", _rollout(T, contacts=base))[0]
    never = success("lean-elbow", _rollout(T))
    assert not never[0] and never[1]["first_contact_step"] is None


def test_tables_markdown_and_csv():
    from wmtrain.evaluate import tables

    rows = tables.tracking_table_rows(
        {
            "baseline-Sit": {
                "E_mpjpe": 0.1642,
                "E_mpjae": 0.0357,
                "E_mpjve": 1.78,
                "E_root_p": 0.1468,
                "E_root_r": 1.49,
                "E_root_v": 0.335,
            }
        }
    )
    md = tables.to_markdown(tables.tracking_header(), rows)
    assert "| experiment | E_mpjpe (m) | E_mpjae (rad) | E_mpjve (rad/s) |" in md and "| baseline-Sit | 0.1642 |" in md
    csv_text = tables.to_csv(
        tables.success_header(["0.20 m", "0.25 m", "0.30 m"]), tables.success_table_rows({"WM+ft": [0.78, 0.92, 0.84]})
    )
    assert csv_text.splitlines() == [
        "experiment,E1_succ (0.20 m),E2_succ (0.25 m),E3_succ (0.30 m)",
        "WM+ft,0.78,0.92,0.84",
    ]
