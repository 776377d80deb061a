"""``annotate``: a robot motion in a scene → per-frame weightlessness labels (pure: no files)."""

from __future__ import annotations

import numpy as np

from wmlabel import dataset as wds
from wmlabel.annotate.config import AnnotateConfig
from wmlabel.annotate.contacts import ContactReplay, remove_flickers
from wmlabel.annotate.hierarchy import active_joints, body_joint_masks, default_root_contact_bodies
from wmlabel.annotate.labels import summarize, weightless_interval, wm_target
from wmlabel.annotate.support import com_in_support as _in_support
from wmlabel.annotate.support import convex_hull_xy, load_shares
from wmlabel.errors import InputError
from wmlabel.motion import Labels, RobotMotion
from wmlabel.scene.model import Scene


def prepare_scene(scene: Scene, motion: RobotMotion) -> Scene:
    """The scene in the robot frame: as is when ``scene.frame == "robot"``, else mapped with the
    retarget's recorded scale (see :mod:`wmlabel.scene.mapping`)."""
    if scene.frame == "robot":
        return scene
    from wmlabel.scene.mapping import human_to_robot

    return human_to_robot(scene, motion.metadata)


def annotate(motion: RobotMotion, profile, scene: Scene, config: AnnotateConfig | None = None, *, replay: ContactReplay | None = None) -> Labels:
    """Label ``motion`` (a clip of ``profile``) in ``scene`` with the paper's auto-labelling strategy.

    Per frame: contacts (robot geoms within ``contact_distance_m`` of the scene), the CoM and its
    projection P(t), the support polygon S(t), the supporting contacts C(t) under the support rule,
    A(t), and the weightless interval I; ``wm_target`` = A(t) inside I, all ones outside.
    ``replay`` may pass a prebuilt :class:`ContactReplay` for the same profile, scene and distance
    (a batch over one scene builds it once)."""
    cfg = config or AnnotateConfig()
    if motion.robot != profile.name or list(motion.joint_names) != list(profile.joint_names):
        raise InputError(f"clip '{motion.clip_id}' is for robot '{motion.robot}' ({len(motion.joint_names)} joints), not '{profile.name}' ({profile.num_dof} joints)")
    if motion.num_frames == 0:
        raise InputError(f"clip '{motion.clip_id}' has no frames")
    for name, arr in (("root_pos_m", motion.root_pos_m), ("root_quat_wxyz", motion.root_quat_wxyz), ("dof_pos_rad", motion.dof_pos_rad)):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"clip '{motion.clip_id}': {name} has non-finite values")
    scene_r = prepare_scene(scene, motion)
    if replay is None or replay.scene is not scene_r:
        replay = ContactReplay(profile, scene_r, cfg.contact_distance_m)
    T = motion.num_frames
    qpos = profile.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad)
    raw = replay.run(qpos)

    # ---- per-body contact mask, flicker filter
    nb = replay.model.nbody
    body_names = replay.body_names
    mask_raw = raw.body_mask(nb)
    min_frames = int(round(cfg.min_contact_duration_s * motion.fps))
    mask = remove_flickers(mask_raw, min_frames)
    keep = mask[raw.frame, raw.body]  # contact points of bodies still in contact
    pts, nrm, pbody, pframe, pgeom = raw.pos_m[keep], raw.normal[keep], raw.body[keep], raw.frame[keep], raw.geom[keep]
    off = np.searchsorted(pframe, np.arange(T + 1))

    foot_ids = np.array([replay.model.body(b).id for b in profile.foot_bodies], dtype=np.int64)
    is_foot = np.zeros(nb, dtype=bool)
    is_foot[foot_ids] = True
    rooted = cfg.root_contact_bodies if cfg.root_contact_bodies is not None else default_root_contact_bodies(profile)
    unknown = [b for b in rooted if _body_id(replay.model, b) < 0]
    if unknown:
        raise InputError(f"root_contact_bodies names bodies that {profile.name} lacks: {unknown}")
    sole = np.zeros(replay.model.ngeom, dtype=bool)
    for g in profile.sole_geoms:
        sole[replay.model.geom(g).id] = True
    upward = nrm[:, 2] >= cfg.support_normal_min_z if len(nrm) else np.zeros(0, dtype=bool)
    support_pt = sole[pgeom] & upward & is_foot[pbody]

    nonfoot = np.any(mask & ~is_foot[None, :], axis=1)
    nonfoot[:] = nonfoot & np.any(mask[:, 1:], axis=1)  # world body (0) never in contact
    friction = cfg.friction_coefficient if cfg.friction_coefficient is not None else scene_r.friction

    supporting = mask.copy()
    com = raw.com_pos_m
    hulls: list[np.ndarray] = []
    in_support = np.zeros(T, dtype=bool)

    for t in range(T):
        s, e = off[t], off[t + 1]
        sp = support_pt[s:e]
        hull = convex_hull_xy(pts[s:e][sp, :2]) if sp.any() else np.zeros((0, 2))
        hulls.append(hull)
        in_support[t] = _in_support(com[t, :2], hull, cfg.support_tolerance_m)
        if cfg.support_rule == "load" and nonfoot[t]:
            fb = foot_ids[mask[t, foot_ids]]
            if len(fb):

                shares = load_shares(pts[s:e], nrm[s:e], com[t], friction, cfg.load_regularization)
                bodies_t = pbody[s:e]
                for f in fb:
                    if shares[bodies_t == f].sum() <= cfg.load_share_threshold:
                        supporting[t, f] = False

    interval = weightless_interval(in_support, nonfoot)
    masks = body_joint_masks(profile, body_names, rooted)
    active = active_joints(supporting, masks, profile.joint_names.index(profile.waist_joint))
    target = wm_target(interval, active)

    contact_bodies = [[body_names[b] for b in np.flatnonzero(mask[t])] for t in range(T)]
    supporting_bodies = [[body_names[b] for b in np.flatnonzero(supporting[t])] for t in range(T)]
    params = cfg.to_dict()
    params["root_contact_bodies_used"] = list(rooted)
    params["friction_coefficient_used"] = float(friction)
    md = wds.derive_metadata(motion.full_metadata(), "labels", "annotate", params)
    md.pop("summary", None)
    md["scene"] = scene_r.to_dict()
    out_motion = motion.replace(metadata=md)
    labels = Labels(
        motion=out_motion,
        contact_bodies=contact_bodies,
        contact_points_m=[pts[off[t] : off[t + 1]] for t in range(T)],
        contact_normals=[nrm[off[t] : off[t + 1]] for t in range(T)],
        contact_point_bodies=[[body_names[b] for b in pbody[off[t] : off[t + 1]]] for t in range(T)],
        supporting_bodies=supporting_bodies,
        com_pos_m=com,
        support_polygon_xy_m=hulls,
        com_in_support=in_support,
        weightless_interval=interval,
        joint_active=active,
        wm_target=target,
        metadata={"scene": scene_r.to_dict(), "params": params},
    )
    labels.metadata["summary"] = summarize(labels)
    return labels


def _body_id(model, name: str) -> int:
    import mujoco

    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
