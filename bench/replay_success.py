"""The success rules on the ONE reference replayed kinematically in every condition: what a perfect fixed-trajectory
tracker would score (no physics: bodies pass through a seat that is too high).

    python bench/replay_success.py LABELS [--task sit lie lean-elbow lean-shoulder]

Per task and condition: the reference (``bench/train.py``'s one clip), with the condition applied as ``wmtrain
eval`` applies it, is posed frame by frame; MuJoCo's collision detection gives the contacts; the Rollout is the
reference itself (zero tracking error) and ``success`` judges it. Printed: one line per condition with the
decision and the quantities it used.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np


def replay_rollout(ref, profile, info: dict):
    """The Rollout of a perfect kinematic replay of ``ref`` in its scene (contacts by ``mj_collision``)."""
    from wmlabel.scene.model import build_model, scene_geom_ids
    from wmtrain.evaluate.protocol import contact_pairs
    from wmtrain.evaluate.rollout import Rollout

    m = build_model(profile, ref.scene)
    d = mujoco.MjData(m)
    elements = scene_geom_ids(m)
    names = [m.body(i).name for i in range(m.nbody)]
    torso = m.body("torso_link").id
    qpos = profile.qpos_from(ref.root_pos_m, ref.root_quat_wxyz, ref.dof_pos_rad)
    contacts, torso_q = [], []
    for k in range(len(qpos)):
        d.qpos[:] = qpos[k]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        contacts.append(contact_pairs(m, d, names, elements))
        torso_q.append(d.xquat[torso].copy())
    state = (ref.root_pos_m, ref.root_quat_wxyz, ref.root_lin_vel_m_s, ref.dof_pos_rad, ref.dof_vel_rad_s,
             ref.body_pos_m)
    kinds = {b.name: b.kind for b in ref.scene.boxes} if ref.scene is not None else {}
    return Rollout(ref.dt_s, *state, *state, contacts=contacts, fell=False, body_names=list(ref.body_names),
                   joint_names=list(ref.joint_names), info={"scene_kinds": kinds, **info},
                   torso_quat_wxyz=np.array(torso_q))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("labels", type=Path)
    ap.add_argument("--task", nargs="+", default=["sit", "lie", "lean-elbow", "lean-shoulder"])
    a = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).parent))
    from train import REFERENCES

    from wmlabel.robots import get_profile
    from wmtrain.env.reference import load_reference
    from wmtrain.evaluate.conditions import conditions
    from wmtrain.evaluate.protocol import condition_reference
    from wmtrain.evaluate.success import success

    profile = get_profile("g1_23dof")
    for task in a.task:
        base = load_reference(a.labels, REFERENCES[task], profile, 0.02)
        for c in conditions(task):
            ref = condition_reference(base, c, None, profile)
            info = {"raise_m": float(c.value)} if task.startswith("lean") else {}
            ok, detail = success(task, replay_rollout(ref, profile, info))
            shown = {k: round(v, 3) if isinstance(v, float) else v for k, v in detail.items() if k != "success"}
            print(f"{task:14s} {c.label:18s} {'success' if ok else 'fail':8s} {shown}")


if __name__ == "__main__":
    main()
