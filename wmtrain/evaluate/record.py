"""Rerun recordings of a roll-out: robot capsules per control step, reference bodies, scene boxes; with a WM run,
each joint's geoms coloured by its gate value w_t, beside the reference's weightless labels and the contacts."""

from __future__ import annotations

from pathlib import Path

import numpy as np

ACTIVE_RGB = (60, 130, 220)  # w = 1: the joint's PD torque applies in full
WEIGHTLESS_RGB = (230, 60, 50)  # w = 0: no torque (weightless)


def gate_colors(w) -> np.ndarray:
    """(..., 3) uint8 colours of gate values w ∈ [0, 1]: blue (active, 1) to red (weightless, 0)."""

    w = np.clip(np.asarray(w, dtype=float), 0.0, 1.0)[..., None]
    return np.round(w * np.array(ACTIVE_RGB) + (1.0 - w) * np.array(WEIGHTLESS_RGB)).astype(np.uint8)


def geom_joint_index(model, geoms, joint_names) -> np.ndarray:
    """For each geom, the index (in ``joint_names``' order) of the hinge that moves its body; −1 for bodies moved
    by no named hinge (the pelvis)."""

    of_body = {int(model.joint(j).bodyid[0]): i for i, j in enumerate(joint_names)}
    return np.array([of_body.get(int(model.geom_bodyid[g]), -1) for g in geoms], dtype=int)


def record_rerun(env, ro, path: Path) -> None:
    """Robot capsules per step (from its MuJoCo geoms), reference body positions, scene boxes; written atomically.

    ``ro`` needs ``qpos`` (S+1, nq) world, wxyz, ``ref_step`` (S+1,) and ``rewards`` (S,); frames world Z-up.
    Optional: ``gate_w`` (S+1, K) the WM gate per step (profile joint order): geoms are coloured by their joint's
    w (blue active → red weightless) and ``gate/<joint>`` scalars logged; ``labels`` (the reference's Labels):
    ``labels/wm_target/<joint>``, ``labels/weightless_interval`` and the labelled contact bodies as points on the
    reference; ``contacts`` (S+1 sets of (robot body, scene element)): the robot's contacts as green points and a
    text line per step."""
    import os
    import tempfile

    import mujoco
    import rerun as rr

    from wmlabel import rotations as rot

    m = env.base_model
    d = mujoco.MjData(m)
    robot_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0]
    caps = [g for g in robot_geoms if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE]
    spheres = [g for g in robot_geoms if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".rrd", dir=path.parent)
    os.close(fd)
    rec = rr.RecordingStream("wmtrain_play")
    rec.save(tmp)
    _log_static(rec, env)
    dt = env.cfg.control_dt_s
    gate_w = getattr(ro, "gate_w", None)
    labels = getattr(ro, "labels", None)
    contacts = getattr(ro, "contacts", None)
    joints = list(env.reference.joint_names)
    cap_j, sph_j = geom_joint_index(m, caps, joints), geom_joint_index(m, spheres, joints)
    ref_names = list(env.reference.body_names)

    def colors(w, idx):
        if w is None:
            return ACTIVE_RGB
        full = np.append(np.asarray(w, dtype=float), 1.0)  # index −1 → 1.0 (no hinge: shown active)
        return gate_colors(full[idx])

    for k, q in enumerate(ro.qpos):
        w = gate_w[min(k, len(gate_w) - 1)] if gate_w is not None and len(gate_w) else None
        rec.set_time("step", sequence=k)
        rec.set_time("time", duration=k * dt)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        R = d.geom_xmat[caps].reshape(-1, 3, 3)
        half = m.geom_size[caps, 1]
        start = d.geom_xpos[caps] - R[:, :, 2] * half[:, None]  # rerun capsules grow from one end along local +z
        quats = rot.quat_from_matrix(R)
        rec.log(
            "world/robot/capsules",
            rr.Capsules3D(
                lengths=2 * half,
                radii=m.geom_size[caps, 0],
                translations=start,
                quaternions=[rr.Quaternion(xyzw=rot.wxyz_to_xyzw(qq)) for qq in quats],
                colors=colors(w, cap_j),
            ),
        )
        if spheres:
            rec.log(
                "world/robot/spheres",
                rr.Points3D(d.geom_xpos[spheres], radii=m.geom_size[spheres, 0], colors=colors(w, sph_j)),
            )
        ref_k = min(int(ro.ref_step[k]), env.reference.num_steps - 1)
        rec.log(
            "world/reference/bodies", rr.Points3D(env.reference.body_pos_m[ref_k], radii=0.02, colors=[230, 120, 40])
        )
        _log_gate_labels_contacts(rec, m, d, env, k, ref_k, w, joints, labels, contacts, ref_names)
        if k > 0:
            rec.log("reward", rr.Scalars(float(ro.rewards[k - 1])))
    rec.flush()
    if hasattr(rec, "disconnect"):
        rec.disconnect()
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def _log_static(rec, env) -> None:
    """The world frame, the scene boxes and the ground."""
    import rerun as rr

    from wmlabel import rotations as rot

    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    scene = env.reference.scene
    if scene is not None and scene.boxes:
        rec.log(
            "world/scene",
            rr.Boxes3D(
                centers=[b.center_m for b in scene.boxes],
                half_sizes=[b.half_size_m for b in scene.boxes],
                quaternions=[rr.Quaternion(xyzw=rot.wxyz_to_xyzw(np.asarray(b.quat_wxyz))) for b in scene.boxes],
                labels=[b.name for b in scene.boxes],
                colors=[190, 150, 100],
            ),
            static=True,
        )
    rec.log(
        "world/ground",
        rr.Boxes3D(centers=[[0, 0, -0.005]], half_sizes=[[3, 3, 0.005]], colors=[140, 140, 140]),
        static=True,
    )


def _log_gate_labels_contacts(rec, m, d, env, k, ref_k, w, joints, labels, contacts, ref_names) -> None:
    """Step k's gate scalars, the robot's contacts (points at the bodies, a text line) and the reference's labels
    (wm_target per joint, the weightless interval, the labelled contact bodies on the reference)."""
    import rerun as rr

    if w is not None:
        for j, name in enumerate(joints):
            rec.log(f"gate/{name}", rr.Scalars(float(w[j])))
    if contacts is not None and k < len(contacts):
        pairs = sorted(contacts[k])
        rec.log("contacts/robot", rr.TextDocument("\n".join(f"{b} — {e}" for b, e in pairs) or "(none)"))
        ids = [m.body(b).id for b, _ in pairs]
        rec.log("world/robot/contacts", rr.Points3D(d.xpos[ids] if ids else np.zeros((0, 3)), radii=0.04,
                                                    colors=[40, 200, 80], labels=[e for _, e in pairs]))
    if labels is not None:
        lk = min(ref_k, len(labels.wm_target) - 1)
        for j, name in enumerate(joints):
            rec.log(f"labels/wm_target/{name}", rr.Scalars(float(labels.wm_target[lk][j])))
        rec.log("labels/weightless_interval", rr.Scalars(float(bool(labels.weightless_interval[lk]))))
        cb = [b for b in labels.contact_bodies[lk] if b in ref_names]
        pts = env.reference.body_pos_m[ref_k][[ref_names.index(b) for b in cb]] if cb else np.zeros((0, 3))
        rec.log("world/reference/label_contacts", rr.Points3D(pts, radii=0.035, colors=[250, 200, 40], labels=cb))
