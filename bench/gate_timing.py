"""When does the WM gate open, against when the reference's pelvis would land, on each condition's furniture?

    python bench/gate_timing.py LABELS WM_CHECKPOINT --task sit [--reference demo_sit_025cm]

Kinematic, no policy: the ONE reference clip is replayed in each condition's scene (``wmtrain eval``'s condition
scenes) and MuJoCo's collision detection says at which control step the support body first touches the support
(pelvis on the chair, torso on the bed). Against it: the step at which the labels open (mean ``wm_target`` over
the joints the labels ever relax < 0.5) and at which the WM, fed the reference's own joint trajectory (what it sees
when the robot tracks perfectly), opens. A robot that tracks the reference therefore relaxes at the same time on
every chair; the printed gaps say how far it falls (or how long it pushes against a seat it already touches).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco
import numpy as np

SUPPORT = {"sit": ("pelvis", "chair"), "lie": ("torso_link", "bed")}


def landing_step(ref, profile, body: str, kind: str) -> tuple[int | None, float]:
    """(first control step at which ``body`` touches a scene box of ``kind`` when the reference is replayed,
    the body's height above that box top then (m))."""
    from wmlabel.scene.model import build_model, scene_geom_ids
    from wmtrain.evaluate.protocol import contact_pairs

    m = build_model(profile, ref.scene)
    d = mujoco.MjData(m)
    elements = scene_geom_ids(m)
    names = [m.body(i).name for i in range(m.nbody)]
    boxes = {b.name for b in ref.scene.boxes if b.kind == kind}
    qpos = profile.qpos_from(ref.root_pos_m, ref.root_quat_wxyz, ref.dof_pos_rad)
    for k in range(ref.num_steps):
        d.qpos[:] = qpos[k]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        if any(b == body and e in boxes for b, e in contact_pairs(m, d, names, elements)):
            return k, float(ref.root_pos_m[k, 2])
    return None, float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("labels", type=Path)
    ap.add_argument("wm", type=Path)
    ap.add_argument("--task", default="sit", choices=sorted(SUPPORT))
    ap.add_argument("--reference", default=None)
    a = ap.parse_args()
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from gate_trace import wm_on_reference
    from train import REFERENCES

    from wmlabel.motion import load_labels
    from wmlabel.robots import get_profile
    from wmtrain.env.reference import find_labels_file, load_reference
    from wmtrain.evaluate.conditions import conditions
    from wmtrain.evaluate.protocol import condition_reference

    clip = a.reference or REFERENCES[a.task]
    profile = get_profile("g1_23dof")
    base = load_reference(a.labels, clip, profile, 0.02)
    lab = load_labels(find_labels_file(a.labels, clip))
    target = np.asarray(lab.wm_target, dtype=float)[: base.num_steps]
    relaxed = np.nonzero((target < 0.5).any(axis=0))[0]
    w_ref = wm_on_reference(str(a.wm), base, profile)

    def first(x):
        i = np.nonzero(x)[0]
        return int(i[0]) if len(i) else None

    label_open = first(target[:, relaxed].mean(axis=1) < 0.5)
    wm_open = first(w_ref[:, relaxed].mean(axis=1) < 0.5)
    rows = []
    body, kind = SUPPORT[a.task]
    for c in conditions(a.task):
        ref = condition_reference(base, c, None, profile)
        k, z = landing_step(ref, profile, body, kind)
        rows.append({"condition": c.label, "support_contact_step": k, "pelvis_z_at_contact_m": z,
                     "label_open_step": label_open, "wm_on_reference_open_step": wm_open,
                     "pelvis_z_at_wm_open_m": None if wm_open is None else float(base.root_pos_m[wm_open, 2]),
                     "wm_open_minus_contact_s": None if (k is None or wm_open is None) else (wm_open - k) * 0.02})
    print(json.dumps({"clip": clip, "relaxed_joints": [profile.joint_names[j] for j in relaxed], "rows": rows},
                     indent=2))


if __name__ == "__main__":
    main()
