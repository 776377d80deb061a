"""``annotate``: a robot motion in a scene → per-frame weightlessness labels (pure: no files)."""

from __future__ import annotations

import numpy as np

from wmlabel import dataset as wds
from wmlabel.annotate.config import DERIVED_SUFFIX, AnnotateConfig
from wmlabel.annotate.contacts import ContactReplay
from wmlabel.annotate.hierarchy import active_joints, body_joint_masks, default_root_contact_bodies
from wmlabel.annotate.labels import summarize, weightless_interval, wm_target
from wmlabel.annotate.support import distances_outside, hulls_by_frame, load_shares_flat
from wmlabel.errors import InputError
from wmlabel.geometry import hysteresis, min_duration
from wmlabel.motion import Labels, RobotMotion
from wmlabel.scene.model import Scene


def prepare_scene(scene: Scene, motion: RobotMotion) -> Scene:
    """The scene in the robot frame: as is when ``scene.frame == "robot"``, else mapped with the
    retarget's recorded scale (see :mod:`wmlabel.scene.mapping`)."""
    if scene.frame == "robot":
        return scene
    from wmlabel.scene.mapping import human_to_robot

    return human_to_robot(scene, motion.metadata)


def annotate(
    motion: RobotMotion,
    profile,
    scene: Scene,
    config: AnnotateConfig | None = None,
    *,
    replay: ContactReplay | None = None,
) -> Labels:
    """Label ``motion`` (a clip of ``profile``) in ``scene`` with the paper's auto-labelling strategy.

    Per frame: contacts (robot geoms within ``contact_distance_m`` of the scene), the CoM and its
    projection P(t), the support polygon S(t), the supporting contacts C(t) under the support rule,
    A(t), and the weightless interval I; ``wm_target`` = A(t) inside I, all ones outside.
    ``replay`` may pass a prebuilt :class:`ContactReplay` for the same profile, scene and distance
    (a batch over one scene builds it once)."""
    cfg = config or AnnotateConfig()
    motion.check_for(profile)
    scene_r = prepare_scene(scene, motion)
    replay = _replay_for(replay, profile, scene_r, cfg.replay_distance_m)
    T = motion.num_frames
    qpos = profile.qpos_from(motion.root_pos_m, motion.root_quat_wxyz, motion.dof_pos_rad)
    raw = replay.run(qpos)

    # ---- per-body contact states (hysteresis, minimum duration) and the contact points they keep
    nb, body_names = replay.model.nbody, replay.body_names
    mask_raw, mask, keep = contact_states(raw, nb, cfg, motion.fps)
    pts, nrm, pbody, pframe, pgeom = raw.pos_m[keep], raw.normal[keep], raw.body[keep], raw.frame[keep], raw.geom[keep]
    off = np.searchsorted(pframe, np.arange(T + 1))

    foot_ids = np.array([replay.model.body(b).id for b in profile.foot_bodies], dtype=np.int64)
    is_foot = np.zeros(nb, dtype=bool)
    is_foot[foot_ids] = True
    rooted = _root_contact_bodies(cfg, profile, replay.model)
    support_pt = _sole_support_points(replay.model, profile, nrm, pgeom, pbody, is_foot, cfg.support_normal_min_z)

    nonfoot = np.any(mask & ~is_foot[None, :], axis=1)
    nonfoot[:] = nonfoot & np.any(mask[:, 1:], axis=1)  # world body (0) never in contact
    friction = cfg.friction_coefficient if cfg.friction_coefficient is not None else scene_r.friction

    supporting, com = mask.copy(), raw.com_pos_m
    foot_threshold = _foot_thresholds(cfg, profile)
    # S(t) and P(t) ∈ S(t), all frames at once
    hulls = hulls_by_frame(pts[support_pt, :2], pframe[support_pt], T)
    in_support = distances_outside(com[:, :2], hulls) <= cfg.support_tolerance_m
    # load rule: quasi-static balance in the frames with a non-foot contact and a foot contact
    if cfg.support_rule == "load":
        frames_lb = np.flatnonzero(nonfoot & mask[:, foot_ids].any(axis=1))
        contacts = (pts, nrm, pframe, pbody)
        _apply_load_rule(supporting, frames_lb, contacts, com, foot_ids, foot_threshold, friction, cfg)

    interval_raw = weightless_interval(in_support, nonfoot)
    interval = min_duration(interval_raw, _frames(cfg.min_interval_duration_s, motion.fps))
    masks = body_joint_masks(profile, body_names, rooted)
    active = active_joints(supporting, masks, profile.joint_names.index(profile.waist_joint))
    target = wm_target(interval, active)

    used = {"root_contact_bodies": list(rooted), "friction_coefficient": float(friction)}
    used["contact_release_distance_m"] = cfg.release_distance_m
    used["load_share_threshold"] = {b: float(v) for b, v in zip(profile.foot_bodies, foot_threshold)}
    params = {**cfg.to_dict(), **{f"{k}{DERIVED_SUFFIX}": v for k, v in used.items()}}
    labels = Labels(
        motion=_labelled_motion(motion, params, scene_r),
        contact_bodies=_names_per_row(mask, body_names),
        contact_bodies_raw=_names_per_row(mask_raw, body_names),
        contact_points_m=np.split(pts, off[1:-1]),
        contact_normals=np.split(nrm, off[1:-1]),
        contact_point_bodies=_names_per_point(pbody, off, body_names),
        supporting_bodies=_names_per_row(supporting, body_names),
        com_pos_m=com,
        support_polygon_xy_m=hulls,
        com_in_support=in_support,
        weightless_interval=interval,
        weightless_interval_raw=interval_raw,
        joint_active=active,
        wm_target=target,
        metadata={"scene": scene_r.to_dict(), "params": params},
    )
    labels.metadata["summary"] = summarize(labels)
    return labels


def contact_states(raw, num_bodies: int, cfg: AnnotateConfig, fps: float):
    """Per-body contact states of a replay's raw contacts (docs/labelling.md, "Contact states").

    Returns ``(within, state, keep)``: (T, B) bool bodies within the contact distance frame by frame; (T, B)
    bool contact states (on within the contact distance, off beyond the release distance, then the minimum
    contact duration); (n,) bool the raw contact points kept: those of bodies in contact within the contact
    distance or, in a frame where only the hysteresis holds the body (nothing within the contact distance),
    those within the release distance."""
    dist = raw.body_distance_m(num_bodies)
    within = dist <= cfg.contact_distance_m
    state = min_duration(hysteresis(within, dist > cfg.release_distance_m), _frames(cfg.min_contact_duration_s, fps))
    keep = state[raw.frame, raw.body] & ((raw.dist_m <= cfg.contact_distance_m) | ~within[raw.frame, raw.body])
    return within, state, keep


def _frames(duration_s: float, fps: float) -> int:
    """A duration in seconds as a whole number of frames at ``fps`` (at least 1)."""
    return max(1, int(round(duration_s * fps)))


def _replay_for(replay: ContactReplay | None, profile, scene: Scene, contact_distance_m: float) -> ContactReplay:
    """``replay`` when it was built for this profile, scene and contact distance, else a new one."""
    if (
        replay is None
        or replay.scene is not scene
        or replay.profile is not profile
        or replay.contact_distance_m != float(contact_distance_m)
    ):
        replay = ContactReplay(profile, scene, contact_distance_m)
    return replay


def _root_contact_bodies(cfg: AnnotateConfig, profile, model) -> tuple[str, ...]:
    """The bodies whose contacts count as the root's (configured, or the profile's hip and thigh links)."""
    rooted = cfg.root_contact_bodies if cfg.root_contact_bodies is not None else default_root_contact_bodies(profile)
    unknown = [b for b in rooted if _body_id(model, b) < 0]
    if unknown:
        raise InputError(f"root_contact_bodies names bodies that {profile.name} lacks: {unknown}")
    return tuple(rooted)


def _foot_thresholds(cfg: AnnotateConfig, profile) -> np.ndarray:
    """Per foot body: the load share above which it supports (configured, or its leg's mass share plus margin)."""
    return np.array(
        [
            cfg.load_share_threshold
            if cfg.load_share_threshold is not None
            else leg_mass_share(profile, b) + cfg.load_share_margin
            for b in profile.foot_bodies
        ]
    )


def _sole_support_points(model, profile, normals, geoms, bodies, is_foot, normal_min_z: float) -> np.ndarray:
    """(n,) bool: contact points that add to S(t): on a sole geom of a foot, on a surface facing up."""
    sole = np.zeros(model.ngeom, dtype=bool)
    for g in profile.sole_geoms:
        sole[model.geom(g).id] = True
    upward = normals[:, 2] >= normal_min_z if len(normals) else np.zeros(0, dtype=bool)
    return sole[geoms] & upward & is_foot[bodies]


def _apply_load_rule(supporting, frames_lb, contacts, com, foot_ids, foot_threshold, friction, cfg) -> None:
    """The load rule, in place on the (T, nbody) ``supporting`` mask: in the frames ``frames_lb`` (a non-foot and a
    foot contact), a foot stays in C(t) only when its quasi-static load share exceeds its threshold.
    ``contacts`` = (points, normals, frame, body) of the contact points, sorted by frame."""
    pts, nrm, pframe, pbody = contacts
    T, nb = supporting.shape
    lb = np.zeros(T, dtype=bool)
    lb[frames_lb] = True
    sel = np.flatnonzero(lb[pframe])
    sel = sel[_reduce_points(pts[sel], nrm[sel], pframe[sel], pbody[sel])]
    owner = np.searchsorted(frames_lb, pframe[sel])
    sh = load_shares_flat(
        pts[sel], nrm[sel], owner, com[frames_lb], friction, cfg.load_regularization, bodies=pbody[sel]
    )
    # share of each (frame, foot)
    foot_share = np.zeros((len(frames_lb), len(foot_ids)))
    fidx = np.full(nb, -1)
    fidx[foot_ids] = np.arange(len(foot_ids))
    on_foot = fidx[pbody[sel]] >= 0
    np.add.at(foot_share, (owner[on_foot], fidx[pbody[sel]][on_foot]), sh[on_foot])
    low = foot_share <= foot_threshold[None, :]
    rows = supporting[frames_lb]
    rows[:, foot_ids] = rows[:, foot_ids] & ~low
    supporting[frames_lb] = rows


def _labelled_motion(motion: RobotMotion, params: dict, scene: Scene) -> RobotMotion:
    """The motion with the labels' metadata: the annotate stage recorded with ``params``, the scene used."""
    md = wds.derive_metadata(motion.full_metadata(), "labels", "annotate", params)
    md.pop("summary", None)
    md["scene"] = scene.to_dict()
    return motion.replace(metadata=md)


def _names_per_point(pbody: np.ndarray, off: np.ndarray, body_names: list[str]) -> list[list[str]]:
    """Per frame (contact points of frame t are ``[off[t], off[t + 1])``): the body name of each contact point."""
    point_names = np.array(body_names, dtype=object)[pbody].tolist()
    return [point_names[off[t] : off[t + 1]] for t in range(len(off) - 1)]


def leg_mass_share(profile, foot_body: str) -> float:
    """Mass of the leg that ends in ``foot_body`` (the subtree of the first joint below the root on
    its chain, e.g. the hip pitch link) as a share of the robot's mass."""
    top = profile.chain_to_root(profile.joint_of_body(foot_body))[-1]
    m = profile.model
    return float(m.body_subtreemass[m.joint(top).bodyid[0]] / profile.total_mass_kg)


def _names_per_row(mask: np.ndarray, names: list[str]) -> list[list[str]]:
    """Per row of a (T, B) bool mask, the names of its True columns (rows with the same pattern
    share the work)."""
    keys = np.packbits(mask, axis=1)
    cache: dict[bytes, list[str]] = {}
    out = []
    for t in range(len(mask)):
        kb = keys[t].tobytes()
        got = cache.get(kb)
        if got is None:
            got = cache[kb] = [names[b] for b in np.flatnonzero(mask[t])]
        out.append(list(got))
    return out


def _body_id(model, name: str) -> int:
    import mujoco

    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


def _reduce_points(points: np.ndarray, normals: np.ndarray, frames: np.ndarray, bodies: np.ndarray) -> np.ndarray:
    """Indices (sorted) of the contact points kept for the force balance: per (frame, body), the
    points extreme along ± two tangents of the group's mean normal (at most 4 per group). For
    points sharing a normal (a sole on flat ground) the kept ones span the same forces and moments
    as all of them, so the balance is unchanged while the problem shrinks from ~30 to ~12 points."""
    n = len(points)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.lexsort((bodies, frames))
    key_f, key_b = frames[order], bodies[order]
    starts = np.flatnonzero(np.r_[True, (key_f[1:] != key_f[:-1]) | (key_b[1:] != key_b[:-1])])
    group = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, n]))
    nm = np.add.reduceat(normals[order], starts, axis=0)
    nlen = np.linalg.norm(nm, axis=1, keepdims=True)
    mixed = nlen[:, 0] < 1e-6  # opposing normals (a body between two surfaces): keep all its points
    nm = np.where(mixed[:, None], np.array([[0.0, 0.0, 1.0]]), nm / np.maximum(nlen, 1e-12))
    helper = np.where(np.abs(nm[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    t1 = np.cross(nm, helper)
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-12)
    t2 = np.cross(nm, t1)
    p = points[order]
    q = np.stack([np.einsum("ij,ij->i", p, t1[group]), np.einsum("ij,ij->i", p, t2[group])], axis=1)
    q = np.concatenate([q, -q], axis=1)  # (n, 4): ±t1, ±t2
    best = np.maximum.reduceat(q, starts, axis=0)
    hit = q >= best[group] - 1e-12
    idx = np.where(hit, np.arange(n)[:, None], n)
    first = np.minimum.reduceat(idx, starts, axis=0).reshape(-1)
    keep = np.zeros(n, dtype=bool)
    keep[first[first < n]] = True
    keep |= mixed[group]
    return np.sort(order[keep])
