from __future__ import annotations

import math

import numpy as np
import pytest

from wmtrain.env.angles import quat_angle_rad
from wmtrain.evaluate import Rollout, SuccessCriteria, success, tracking_errors

BODIES = ["pelvis", "torso_link", "left_ankle_roll_link", "right_ankle_roll_link"]


def _rollout(T=100, K=3, B=2, dt=0.02, contacts=None, fell=False, kinds=None, bodies=None):
    z = np.zeros
    q = np.tile([1.0, 0, 0, 0], (T, 1))
    if bodies is not None:
        B = len(bodies)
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
        body_names=list(bodies or []),
        torso_quat_wxyz=q.copy(),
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
    # slumped torso: pelvis upright on the seat, torso_link pitched 60° forward → not a sitting posture
    r = _rollout(T, contacts=seated)
    r.torso_quat_wxyz[:] = [math.cos(math.pi / 6), 0, math.sin(math.pi / 6), 0]
    ok, d = success("sit", r)
    assert not ok and d["torso_tilt_rad"] == pytest.approx(math.pi / 3)
    # the rule reads the torso, not the pelvis: a pelvis tilted 60° under an upright torso still sits
    r = _rollout(T, contacts=seated)
    r.root_quat_wxyz[:] = [math.cos(math.pi / 6), math.sin(math.pi / 6), 0, 0]
    assert success("sit", r)[0]
    # 30° of torso lean is within the 45° tolerance
    r = _rollout(T, contacts=seated)
    r.torso_quat_wxyz[:] = [math.cos(math.pi / 12), math.sin(math.pi / 12), 0, 0]
    assert success("sit", r)[0]
    r.torso_quat_wxyz = None
    with pytest.raises(ValueError, match="torso_link"):
        success("sit", r)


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
    # the whole body rocking on the bed (root ±0.3 m/s at 1 Hz, joints still) is an oscillation
    r = _rollout(T, contacts=lying)
    r.root_lin_vel_m_s[:, 0] = 0.3 * np.sin(2 * np.pi * t)
    ok, d = success("lie", r)
    assert not ok and d["root_speed_rms_m_s"] == pytest.approx(0.3 / math.sqrt(2), rel=0.05)
    # not completed: the torso never reaches the bed
    ok, d = success("lie", _rollout(T, contacts=[{("pelvis", "bed_seat")}] * T))
    assert not ok and d["torso_bed_fraction"] == 0.0


def _lean_rollout(T=100, support="left", raise_m=0.2, robot_raise_m=None, dragging=False, contact_body=None):
    """A lean trial: the reference lifts the free foot (the side opposite ``support``) by ``raise_m`` over steps
    30–70; the robot's free foot rises ``robot_raise_m`` (default: as the reference) and, with ``dragging``, stays
    on the ground while the reference has it up; the supporting elbow touches the wall from step 20."""
    free = "right" if support == "left" else "left"
    fa = BODIES.index(f"{free}_ankle_roll_link")
    contacts = []
    for t in range(T):
        c = {(f"{support}_ankle_roll_link", "ground")}
        if t >= 20:
            c.add((contact_body or f"{support}_elbow_link", "wall"))
        if dragging or not 30 <= t < 70:
            c.add((f"{free}_ankle_roll_link", "ground"))
        contacts.append(c)
    r = _rollout(T, contacts=contacts, bodies=BODIES)
    up = np.zeros(T)
    up[30:70] = raise_m
    r.ref_body_pos_m[:, fa, 2] = up
    r.body_pos_m[:, fa, 2] = 0.0 if dragging else up * ((robot_raise_m if robot_raise_m is not None else raise_m)
                                                       / raise_m)
    r.info["raise_m"] = raise_m
    return r


def test_lean_hold():
    T = 100
    ok, d = success("lean-elbow", _lean_rollout(T))
    assert ok and d["first_contact_step"] == 20 and d["lean_hold_fraction"] == 1.0 and d["free_leg_side"] == "right"
    lost = _lean_rollout(T)
    lost.contacts = lost.contacts[:60] + [{c for c in s if c[1] != "wall"} for s in lost.contacts[60:]]
    ok, d = success("lean-elbow", lost)
    assert not ok and d["lean_hold_fraction"] == pytest.approx(0.5)
    # a shoulder lean is not an elbow lean, and the shoulder or the torso on the wall is
    assert not success("lean-shoulder", _lean_rollout(T))[0]
    assert success("lean-shoulder", _lean_rollout(T, contact_body="left_shoulder_yaw_link"))[0]
    assert success("lean-shoulder", _lean_rollout(T, contact_body="torso_link"))[0]
    never = _lean_rollout(T)
    never.contacts = [{c for c in s if c[1] != "wall"} for s in never.contacts]
    ok, d = success("lean-elbow", never)
    assert not ok and d["first_contact_step"] is None


def test_lean_free_leg_must_swing_free_at_the_conditions_height():
    ok, d = success("lean-elbow", _lean_rollout(raise_m=0.3))
    assert ok and d["free_leg_rise_m"] == pytest.approx(0.3) and d["free_leg_clear_fraction"] == 1.0
    # the free foot dragged along the floor while the reference has it raised
    ok, d = success("lean-elbow", _lean_rollout(dragging=True))
    assert not ok and d["free_leg_clear_fraction"] == 0.0 and d["lean_hold_fraction"] == 1.0
    # swinging free, but only 0.1 m up where the condition raises it 0.3 m
    ok, d = success("lean-elbow", _lean_rollout(raise_m=0.3, robot_raise_m=0.1))
    assert not ok and d["free_leg_rise_m"] == pytest.approx(0.1) and d["free_leg_clear_fraction"] == 1.0
    # within the 5 cm tolerance
    assert success("lean-elbow", _lean_rollout(raise_m=0.3, robot_raise_m=0.27))[0]


def test_lean_on_the_right_side():
    # the clip leans on the right: the free leg is the left, the support the right elbow
    ok, d = success("lean-elbow", _lean_rollout(support="right"))
    assert ok and d["free_leg_side"] == "left"
    # the left elbow on the wall does not hold a right-side lean
    ok, d = success("lean-elbow", _lean_rollout(support="right", contact_body="left_elbow_link"))
    assert not ok and d["first_contact_step"] is None
    ok, d = success("lean-shoulder", _lean_rollout(support="right", contact_body="right_shoulder_roll_link"))
    assert ok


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
