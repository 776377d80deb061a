"""The strip of robot snapshots over a labels figure: which frames, the posed geoms, one 3D panel per frame.

Each panel shows the ground, the scene's boxes, the robot's collision capsules and spheres coloured by label state
(blue active, red weightless, as in the paper's figure), the CoM's ground projection and the support polygon S(t).
World frame Z-up, metres.
"""

from __future__ import annotations

import itertools

import numpy as np

from wmlabel.rotations import quat_rotate
from wmlabel.viz.poses import intervals
from wmlabel.viz.style import C_CONTACT, C_SUPPORT, C_WEIGHTLESS, ZOOM_3D

_VIEW_ELEV_DEG, _VIEW_AZIM_DEG = 12.0, -62.0
_BOX_FACES = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]


def letter(i: int) -> str:
    """The panel label of snapshot ``i``: a, b, c, ..."""
    return chr(ord("a") + i)


def snapshot_frames(labels, count: int = 4) -> list[int]:
    """Frames worth showing as poses: the start, just before I, inside I, and the end (evenly spread
    when there is no interval)."""
    T = labels.num_frames
    spans = intervals(np.asarray(labels.weightless_interval, dtype=bool))
    if not spans or count < 3:
        return sorted({int(round(x)) for x in np.linspace(0, T - 1, count)})
    a, b = spans[0]
    picks = [0, max(a - 1, 0), min((a + b) // 2, T - 1), T - 1]
    if count > 4:
        picks += [int(round(x)) for x in np.linspace(0, T - 1, count - 2)[1:-1]]
    return sorted(set(picks))[:count] if len(set(picks)) >= count else sorted(set(picks))


def snapshot_data(labels, profile, count: int) -> dict | None:
    """Capsule/sphere poses and colours at the snapshot frames, or None when the robot can't be posed."""
    from wmlabel.errors import WeightlessError
    from wmlabel.viz.poses import STATE_COLORS_RGB, body_states, robot_poses

    m = labels.motion
    try:
        if profile is None:
            from wmlabel.robots import get_profile

            profile = get_profile(m.robot)
        if list(profile.joint_names) != list(m.joint_names):
            return None
    except WeightlessError:
        return None
    frames = snapshot_frames(labels, count)
    sub = m.replace(
        root_pos_m=m.root_pos_m[frames],
        root_quat_wxyz=m.root_quat_wxyz[frames],
        dof_pos_rad=m.dof_pos_rad[frames],
        dof_vel_rad_s=m.dof_vel_rad_s[frames],
    )
    poses = robot_poses(profile, sub)
    states = body_states(profile, labels.wm_target[frames], len(frames))
    rgb = STATE_COLORS_RGB / 255.0
    return {
        "frames": frames,
        "poses": poses,
        "cap_rgb": rgb[states[:, poses.capsules.body_ids]],
        "sph_rgb": rgb[states[:, poses.spheres.body_ids]],
        "wl": np.asarray(labels.weightless_interval, dtype=bool)[frames],
        "scene": (labels.metadata.get("scene") or None),
        "com": labels.com_pos_m[frames],
        "polys": [labels.support_polygon_xy_m[f] for f in frames],
    }


def _views(starts: np.ndarray, ends: np.ndarray, sphere_pos: np.ndarray) -> tuple[float, np.ndarray]:
    """(half side of every panel's view cube, (n, 3) cube centres at the ground). The view frames the robot, not
    the whole scene (a long bed would shrink it): one common view when the robot stays in place, else each panel
    centred on its own pose at the same scale."""
    n = len(starts)
    pts = np.concatenate([starts, ends, sphere_pos], axis=1)  # (n, P, 3)
    lo, hi = pts.min(axis=1) - 0.15, pts.max(axis=1) + 0.15  # (n, 3)
    own = 0.5 * np.maximum.reduce([hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1], hi[:, 2], np.ones(len(lo))])
    all_lo, all_hi = lo.min(axis=0), hi.max(axis=0)
    common = 0.5 * max(all_hi[0] - all_lo[0], all_hi[1] - all_lo[1], all_hi[2], 1.0)
    if common <= 1.6 * own.max():
        return common, np.tile([(all_lo[0] + all_hi[0]) / 2, (all_lo[1] + all_hi[1]) / 2, 0.0], (n, 1))
    return float(own.max()), np.column_stack([(lo[:, 0] + hi[:, 0]) / 2, (lo[:, 1] + hi[:, 1]) / 2, np.zeros(n)])


def draw_snapshots(fig, snaps: dict, fps: float) -> None:
    """One 3D panel per snapshot frame: ground, scene boxes, capsules (thick segments), CoM, S(t)."""
    from wmlabel.scene import Scene

    frames = snaps["frames"]
    caps = snaps["poses"].capsules
    starts = caps.capsule_start_m()
    ends = starts + quat_rotate(caps.quat_wxyz, np.array([0.0, 0.0, 1.0])) * (2.0 * caps.half_length_m)[None, :, None]
    scene = Scene.from_dict(snaps["scene"]) if snaps["scene"] else None
    boxes = [b.corners_m() for b in scene.boxes] if scene is not None and scene.frame == "robot" else []
    half, centers = _views(starts, ends, snaps["poses"].spheres.pos_m)
    axes = list(np.atleast_1d(fig.subplots(1, len(frames), subplot_kw={"projection": "3d"})))
    width_in = fig.get_figwidth() if hasattr(fig, "get_figwidth") else 11.0
    # metres -> points at this view: the cube of side 2*half spans about 1.7 side lengths on screen
    pts_per_m = (width_in / len(frames)) * 72.0 / (2.0 * half * 1.7) * ZOOM_3D
    el, az = np.radians(_VIEW_ELEV_DEG), np.radians(_VIEW_AZIM_DEG)
    eye = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    for i, (ax, f) in enumerate(zip(axes, frames)):
        ax.computed_zorder = False  # draw in call order (zorder counter): ground, scene, robot far-to-near
        z = itertools.count(1)
        _draw_ground(ax, centers[i], half, z)
        robot_depth = float(np.mean(np.concatenate([starts[i], ends[i]]) @ eye))
        # boxes behind the robot are drawn first and opaque; boxes between it and the eye (a wall on
        # its right, say) after it as outlines, so they never hide it
        _draw_boxes(ax, [c for c in boxes if float(c.mean(axis=0) @ eye) <= robot_depth], z, front=False)
        _draw_support(ax, snaps, i, z)
        _draw_robot(ax, snaps, i, starts[i], ends[i], eye, pts_per_m, z)
        _draw_boxes(ax, [c for c in boxes if float(c.mean(axis=0) @ eye) > robot_depth], z, front=True)
        ax.set_xlim(centers[i][0] - half, centers[i][0] + half)
        ax.set_ylim(centers[i][1] - half, centers[i][1] + half)
        ax.set_zlim(0.0, 2.0 * half)
        ax.set_box_aspect((1, 1, 1), zoom=ZOOM_3D)
        ax.view_init(elev=_VIEW_ELEV_DEG, azim=_VIEW_AZIM_DEG)
        ax.set_axis_off()
        state = "weightless interval" if snaps["wl"][i] else "outside I"
        colour = C_WEIGHTLESS if snaps["wl"][i] else "#333"
        ax.set_title(f"({letter(i)}) frame {f} · {f / fps:.2f} s · {state}", fontsize=8, color=colour, pad=-4)


def _draw_ground(ax, center: np.ndarray, g: float, z) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ground = np.array(
        [[center[0] + dx * g, center[1] + dy * g, 0.0] for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    ax.add_collection3d(Poly3DCollection([ground], facecolor="#e9e9e4", edgecolor="none", alpha=1.0, zorder=next(z)))


def _draw_boxes(ax, corners: list[np.ndarray], z, front: bool) -> None:
    """Scene boxes from their (8, 3) corners: opaque behind the robot, faint outlines in front of it."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for c in corners:
        faces = [c[idx] for idx in _BOX_FACES]
        if front:
            style = {"facecolor": (0.78, 0.63, 0.44, 0.06), "edgecolor": (0.54, 0.42, 0.27, 0.9), "lw": 0.7}
        else:
            style = {"facecolor": "#c8a070", "edgecolor": "#8a6a44", "lw": 0.4, "alpha": 0.8}
        ax.add_collection3d(Poly3DCollection(faces, zorder=next(z), **style), axlim_clip=True)


def _draw_support(ax, snaps: dict, i: int, z) -> None:
    """S(t) on the ground and the CoM dropped onto it (green when P(t) ∈ S(t) outside I, else orange)."""
    poly = np.asarray(snaps["polys"][i], dtype=np.float64).reshape(-1, 2)
    if len(poly):
        ring = np.vstack([poly, poly[:1]])
        ax.plot(ring[:, 0], ring[:, 1], np.full(len(ring), 0.002), color=C_SUPPORT, lw=1.0, zorder=next(z))
    com = snaps["com"][i]
    ax.plot([com[0], com[0]], [com[1], com[1]], [com[2], 0.002], color="#555", lw=0.6, ls=":", zorder=next(z))
    colour = C_SUPPORT if len(poly) and not snaps["wl"][i] else C_CONTACT
    ax.scatter([com[0]], [com[1]], [0.002], color=colour, s=10, depthshade=False, zorder=next(z))


def _draw_robot(
    ax, snaps: dict, i: int, starts: np.ndarray, ends: np.ndarray, eye: np.ndarray, pts_per_m: float, z
) -> None:
    """The capsules as thick round-capped segments and the spheres as discs, in painter's order: far ones first
    (smaller projection on the eye direction), each with a darker outline so overlapping limbs stay apart."""
    caps, sph = snaps["poses"].capsules, snaps["poses"].spheres
    prims = [("c", gi, float((starts[gi] + ends[gi]) @ eye / 2)) for gi in range(len(caps.names))]
    prims += [("s", gi, float(sph.pos_m[i, gi] @ eye)) for gi in range(len(sph.names))]
    for kind, gi, _ in sorted(prims, key=lambda p: p[2]):
        if kind == "c":
            a, b = starts[gi], ends[gi]
            rgb = snaps["cap_rgb"][i, gi]
            lw = max(2.0 * caps.radius_m[gi] * pts_per_m, 1.0)
            xyz = ([a[0], b[0]], [a[1], b[1]], [a[2], b[2]])
            ax.plot(*xyz, color=rgb * 0.55, lw=lw + 1.2, solid_capstyle="round", zorder=next(z))
            ax.plot(*xyz, color=rgb, lw=lw, solid_capstyle="round", zorder=next(z))
        else:
            p, rgb = sph.pos_m[i, gi], snaps["sph_rgb"][i, gi]
            d = 2.0 * sph.radius_m[gi] * pts_per_m
            ax.scatter(
                [p[0]],
                [p[1]],
                [p[2]],
                s=d**2,
                c=[rgb],
                edgecolors=[rgb * 0.55],
                linewidths=0.6,
                depthshade=False,
                zorder=next(z),
            )
