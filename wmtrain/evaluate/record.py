"""Rerun recordings of a roll-out: robot capsules per control step, reference bodies, scene boxes."""

from __future__ import annotations

from pathlib import Path


def record_rerun(env, ro, path: Path) -> None:
    """Robot capsules per step (from its MuJoCo geoms), reference body positions, scene boxes; written atomically.

    ``ro`` needs ``qpos`` (S+1, nq) world, wxyz, ``ref_step`` (S+1,) and ``rewards`` (S,); frames world Z-up."""
    import os
    import tempfile

    import mujoco
    import numpy as np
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
    dt = env.cfg.control_dt_s
    for k, q in enumerate(ro.qpos):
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
                colors=[60, 130, 220],
            ),
        )
        if spheres:
            rec.log(
                "world/robot/spheres",
                rr.Points3D(d.geom_xpos[spheres], radii=m.geom_size[spheres, 0], colors=[60, 130, 220]),
            )
        ref_k = min(int(ro.ref_step[k]), env.reference.num_steps - 1)
        rec.log(
            "world/reference/bodies", rr.Points3D(env.reference.body_pos_m[ref_k], radii=0.02, colors=[230, 120, 40])
        )
        if k > 0:
            rec.log("reward", rr.Scalars(float(ro.rewards[k - 1])))
    rec.flush()
    if hasattr(rec, "disconnect"):
        rec.disconnect()
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)
