"""Static figures (matplotlib, no display needed) of labels and motions, for reports and READMEs.

:func:`plot_labels` draws, against time: the weightless interval I, whether P(t) is in S(t), each
joint's state (active / weightless, with A(t) shown faintly outside the interval, where the WM target
is 1 for every joint), the contact bodies (supporting or not), and the CoM and root heights.
"""

from __future__ import annotations

import io
import itertools
import os
from pathlib import Path

import numpy as np

from wmlabel.dataset import atomic_write_bytes
from wmlabel.viz import default_file_mode
from wmlabel.viz.poses import intervals

# Paper-figure colours: active blue, weightless red; faint versions outside the interval.
C_ACTIVE = "#2a6edc"
C_WEIGHTLESS = "#dc2d28"
C_ACTIVE_FAINT = "#cfdcf3"
C_WEIGHTLESS_FAINT = "#f4d2d0"
C_SUPPORT = "#2aa150"
C_CONTACT = "#f08c14"
C_NONE = "#f4f4f4"
C_INTERVAL = "#dc2d28"
ZOOM_3D = 1.45  # snapshot panels: enlarge the 3D box within its axes


def _group_of(joint: str) -> str:
    for key in ("waist", "hip", "knee", "ankle", "shoulder", "elbow", "wrist"):
        if key in joint:
            side = "left " if joint.startswith("left") else "right " if joint.startswith("right") else ""
            limb = (
                "leg"
                if key in ("hip", "knee", "ankle")
                else "arm"
                if key in ("shoulder", "elbow", "wrist")
                else "waist"
            )
            return (side + limb).strip()
    return "other"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)  # no display needed (safe when a backend is already set)
    import matplotlib.pyplot as plt

    return plt


def _lanes_height_in(height_ratios) -> float:
    return max(3.5, 0.17 * sum(height_ratios) + 1.5)


def _figure(height_ratios, width_in: float = 11.0, height_in: float | None = None):
    plt = _pyplot()
    fig = plt.figure(figsize=(width_in, height_in or _lanes_height_in(height_ratios)), layout="constrained")
    return fig, _lane_axes(fig, height_ratios)


def _lane_axes(fig, height_ratios) -> list:
    axes = fig.subplots(
        len(height_ratios), 1, sharex=True, gridspec_kw={"height_ratios": height_ratios, "hspace": 0.12}
    )
    return list(np.atleast_1d(axes))


def _save(fig, path: str | Path, dpi: int) -> Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    plt.close(fig)
    path = Path(path)
    atomic_write_bytes(path, buf.getvalue())
    os.chmod(path, default_file_mode())  # the atomic write's temp file is 0600
    return path


def _rows(ax, codes: np.ndarray, colors: list[str], t_end_s: float, names: list[str]) -> None:
    """Draw an (R, T) integer code matrix as coloured lanes, one row per name (top to bottom)."""
    from matplotlib.colors import ListedColormap

    R = codes.shape[0]
    ax.imshow(
        codes,
        aspect="auto",
        interpolation="nearest",
        cmap=ListedColormap(colors),
        vmin=-0.5,
        vmax=len(colors) - 0.5,
        extent=(0.0, t_end_s, R - 0.5, -0.5),
    )
    ax.set_yticks(range(R))
    ax.set_yticklabels(names, fontsize=7)
    ax.tick_params(axis="y", length=0)
    for s in ax.spines.values():
        s.set_visible(False)


def _shade(axes, spans_s, label: bool = False) -> None:
    for ax in axes:
        for i, (a, b) in enumerate(spans_s):
            ax.axvspan(
                a,
                b,
                color=C_INTERVAL,
                alpha=0.10,
                lw=0,
                label="weightless interval" if (label and i == 0 and ax is axes[-1]) else None,
                zorder=0,
            )
            for x in (a, b):
                ax.axvline(x, color=C_INTERVAL, lw=0.8, ls="--", alpha=0.8)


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


def plot_labels(
    labels,
    path: str | Path,
    title: str | None = None,
    dpi: int = 150,
    *,
    profile=None,
    poses: bool = True,
    snapshot_count: int = 4,
) -> Path:
    """A PNG summarising a labels clip: interval, support test, per-joint states, contacts, heights.

    With ``poses`` (default), a strip of robot snapshots on top: the collision capsules at a few
    frames (see :func:`snapshot_frames`), coloured by label state as in the paper's figure, in the
    clip's scene. Time runs along x in seconds (frame f at f / fps; a frame's cell spans [f, f+1) / fps).
    """
    from matplotlib.patches import Patch

    m = labels.motion
    T, fps = m.num_frames, m.fps
    t_end = T / fps
    names = list(m.joint_names)
    wl = np.asarray(labels.weightless_interval, dtype=bool)
    active = np.asarray(labels.joint_active, dtype=bool)
    target = np.asarray(labels.wm_target, dtype=np.float64)

    # per-joint code: 0 active in I, 1 weightless (target 0), 2 A(t) outside I, 3 W(t) outside I
    code = np.where(wl[:, None], np.where(target < 0.5, 1, 0), np.where(active, 2, 3)).T
    # group rows: legs, waist, arms, in profile order within each group, with separators
    groups = [_group_of(n) for n in names]
    order_keys = ["left leg", "right leg", "waist", "left arm", "right arm", "other"]
    order = sorted(
        range(len(names)),
        key=lambda k: (order_keys.index(groups[k]) if groups[k] in order_keys else len(order_keys), k),
    )
    code = code[order]
    row_names = [names[k] for k in order]

    contact_bodies = sorted(
        {b for f in labels.contact_bodies for b in f}, key=lambda b: (("ankle" not in b and "foot" not in b), b)
    )
    supp = [set(s) for s in labels.supporting_bodies]
    cont = [set(c) for c in labels.contact_bodies]
    ccode = np.array(
        [[2 if b in supp[t] else 1 if b in cont[t] else 0 for t in range(T)] for b in contact_bodies], dtype=np.int64
    ).reshape(len(contact_bodies), T)
    state_code = np.stack([wl.astype(np.int64), np.asarray(labels.com_in_support, dtype=np.int64)])

    ratios = [2, len(names), max(len(contact_bodies), 1), 5]
    snaps = _snapshot_data(labels, profile, snapshot_count) if poses and T else None
    plt = _pyplot()
    lanes_h = _lanes_height_in(ratios)
    snap_h = 2.6 if snaps else 0.0
    fig = plt.figure(figsize=(11.0, lanes_h + snap_h), layout="constrained")
    if snaps:
        top_fig, lane_fig = fig.subfigures(2, 1, height_ratios=[snap_h, lanes_h])
        _draw_snapshots(top_fig, snaps, fps)
    else:
        lane_fig = fig
    ax_state, ax_joint, ax_contact, ax_h = _lane_axes(lane_fig, ratios)

    _rows(
        ax_state,
        np.stack([state_code[0], 2 + state_code[1]]),
        [C_NONE, C_INTERVAL, C_CONTACT, C_SUPPORT],
        t_end,
        ["interval I", "P(t) ∈ S(t)"],
    )
    _rows(ax_joint, code, [C_ACTIVE, C_WEIGHTLESS, C_ACTIVE_FAINT, C_WEIGHTLESS_FAINT], t_end, row_names)
    for r in range(1, len(order)):
        if groups[order[r]] != groups[order[r - 1]]:
            ax_joint.axhline(r - 0.5, color="white", lw=2.0)
    if contact_bodies:
        _rows(ax_contact, ccode, [C_NONE, C_CONTACT, C_SUPPORT], t_end, contact_bodies)
    else:
        ax_contact.text(
            0.5, 0.5, "no contacts", transform=ax_contact.transAxes, ha="center", va="center", fontsize=8, color="#777"
        )
        ax_contact.set_yticks([])
    ax_contact.set_ylabel("contacts", fontsize=8)
    ax_joint.set_ylabel("joint state", fontsize=8)
    for ax in (ax_state, ax_joint, ax_contact):
        ax.tick_params(axis="x", length=0)

    t = (np.arange(T) + 0.5) / fps
    ax_h.plot(t, labels.com_pos_m[:, 2], color="#333", lw=1.6, label="CoM height")
    ax_h.plot(t, m.root_pos_m[:, 2], color="#888", lw=1.2, ls="-.", label="root height")
    ax_h.set_ylabel("height (m)", fontsize=8)
    ax_h.set_xlabel("time (s)")
    ax_h.set_xlim(0.0, t_end)
    ax_h.grid(alpha=0.3)
    for s in ("top", "right"):
        ax_h.spines[s].set_visible(False)

    spans = [(a / fps, b / fps) for a, b in intervals(wl)]
    _shade([ax_h], spans, label=True)
    for ax in (ax_state, ax_joint, ax_contact):
        for a, b in spans:
            for x in (a, b):
                ax.axvline(x, color="#222", lw=0.8, ls="--", alpha=0.7)
    if snaps:
        for i, f in enumerate(snaps["frames"]):
            x = (f + 0.5) / fps
            ax_h.axvline(x, color="#555", lw=0.6, ls=":")
            ax_h.annotate(
                _letter(i),
                (x, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(0, 2),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=8,
                fontweight="bold",
                color="#333",
            )

    top = ax_state.secondary_xaxis("top", functions=(lambda s: s * fps, lambda f: f / fps))
    top.set_xlabel("frame", fontsize=8)
    top.tick_params(labelsize=7)

    legend = [
        Patch(color=C_ACTIVE, label="active (target 1)"),
        Patch(color=C_WEIGHTLESS, label="weightless (target 0)"),
        Patch(color=C_ACTIVE_FAINT, label="in A(t), outside I"),
        Patch(color=C_WEIGHTLESS_FAINT, label="not in A(t), outside I"),
        Patch(color=C_SUPPORT, label="supporting contact / P ∈ S"),
        Patch(color=C_CONTACT, label="other contact / P ∉ S"),
    ]
    handles, lab = ax_h.get_legend_handles_labels()
    ax_h.legend(handles, lab, fontsize=7, loc="best", frameon=False, ncols=3)
    lane_fig.legend(handles=legend, loc="outside lower center", ncols=6, fontsize=7, frameon=False)
    if title is None:
        when = ", ".join(f"{a:.2f}–{b:.2f} s" for a, b in spans) or "none"
        scene = (labels.metadata.get("scene") or {}).get("name")
        where = f" ({scene})" if scene else ""
        title = f"{m.clip_id}{where}: weightless interval {when}  ·  {len(names)} joints, {T} frames at {fps:g} fps"
    fig.suptitle(title, fontsize=10)
    return _save(fig, path, dpi)


def _letter(i: int) -> str:
    return chr(ord("a") + i)


def _snapshot_data(labels, profile, count: int) -> dict | None:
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


def _draw_snapshots(fig, snaps: dict, fps: float) -> None:
    """One 3D panel per snapshot frame: ground, scene boxes, capsules (thick segments), CoM, S(t)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from wmlabel.scene import Scene

    frames = snaps["frames"]
    caps, sph = snaps["poses"].capsules, snaps["poses"].spheres
    starts = caps.capsule_start_m()
    ends = starts + _axis_z(caps.quat_wxyz) * (2.0 * caps.half_length_m)[None, :, None]
    scene = Scene.from_dict(snaps["scene"]) if snaps["scene"] else None
    boxes = [b.corners_m() for b in scene.boxes] if scene is not None and scene.frame == "robot" else []
    # frame the robot, not the whole scene (a long bed would shrink it): one common view when the
    # robot stays in place, else each panel centred on its own pose at the same scale
    pts = np.concatenate([starts, ends, sph.pos_m], axis=1)  # (n, P, 3)
    lo, hi = pts.min(axis=1) - 0.15, pts.max(axis=1) + 0.15  # (n, 3)
    own = 0.5 * np.maximum.reduce([hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1], hi[:, 2], np.ones(len(lo))])
    all_lo, all_hi = lo.min(axis=0), hi.max(axis=0)
    common = 0.5 * max(all_hi[0] - all_lo[0], all_hi[1] - all_lo[1], all_hi[2], 1.0)
    if common <= 1.6 * own.max():
        half = common
        centers = np.tile([(all_lo[0] + all_hi[0]) / 2, (all_lo[1] + all_hi[1]) / 2, 0.0], (len(frames), 1))
    else:
        half = float(own.max())
        centers = np.column_stack([(lo[:, 0] + hi[:, 0]) / 2, (lo[:, 1] + hi[:, 1]) / 2, np.zeros(len(frames))])
    axes = fig.subplots(1, len(frames), subplot_kw={"projection": "3d"})
    axes = list(np.atleast_1d(axes))
    width_in = fig.get_figwidth() if hasattr(fig, "get_figwidth") else 11.0
    # metres -> points at this view: the cube of side 2*half spans about 1.7 side lengths on screen
    pts_per_m = (width_in / len(frames)) * 72.0 / (2.0 * half * 1.7) * ZOOM_3D
    elev, azim = 12.0, -62.0
    eye = np.array(
        [
            np.cos(np.radians(elev)) * np.cos(np.radians(azim)),
            np.cos(np.radians(elev)) * np.sin(np.radians(azim)),
            np.sin(np.radians(elev)),
        ]
    )
    faces_idx = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    for i, (ax, f) in enumerate(zip(axes, frames)):
        center, g = centers[i], half
        ground = np.array(
            [
                [center[0] - g, center[1] - g, 0],
                [center[0] + g, center[1] - g, 0],
                [center[0] + g, center[1] + g, 0],
                [center[0] - g, center[1] + g, 0],
            ]
        )
        ax.computed_zorder = False  # draw in call order (zorder counter): ground, scene, robot far-to-near
        z = itertools.count(1)
        ax.add_collection3d(
            Poly3DCollection([ground], facecolor="#e9e9e4", edgecolor="none", alpha=1.0, zorder=next(z))
        )
        robot_depth = float(np.mean(np.concatenate([starts[i], ends[i]]) @ eye))
        # boxes behind the robot are drawn first and opaque; boxes between it and the eye (a wall on
        # its right, say) after it as outlines, so they never hide it
        behind = [c for c in boxes if float(c.mean(axis=0) @ eye) <= robot_depth]
        front = [c for c in boxes if float(c.mean(axis=0) @ eye) > robot_depth]
        for c in behind:
            ax.add_collection3d(
                Poly3DCollection(
                    [c[idx] for idx in faces_idx],
                    facecolor="#c8a070",
                    edgecolor="#8a6a44",
                    lw=0.4,
                    alpha=0.8,
                    zorder=next(z),
                ),
                axlim_clip=True,
            )
        poly = np.asarray(snaps["polys"][i], dtype=np.float64).reshape(-1, 2)
        if len(poly):
            ring = np.vstack([poly, poly[:1]])
            ax.plot(ring[:, 0], ring[:, 1], np.full(len(ring), 0.002), color=C_SUPPORT, lw=1.0, zorder=next(z))
        com = snaps["com"][i]
        ax.plot([com[0], com[0]], [com[1], com[1]], [com[2], 0.002], color="#555", lw=0.6, ls=":", zorder=next(z))
        ax.scatter(
            [com[0]],
            [com[1]],
            [0.002],
            color=C_SUPPORT if len(poly) and not snaps["wl"][i] else C_CONTACT,
            s=10,
            depthshade=False,
            zorder=next(z),
        )
        # painter's order: far capsules first (smaller projection on the eye direction), each with a
        # darker outline so overlapping limbs stay distinguishable
        prims = [("c", gi, float((starts[i, gi] + ends[i, gi]) @ eye / 2)) for gi in range(len(caps.names))]
        prims += [("s", gi, float(sph.pos_m[i, gi] @ eye)) for gi in range(len(sph.names))]
        for kind, gi, _ in sorted(prims, key=lambda p: p[2]):
            if kind == "c":
                a, b = starts[i, gi], ends[i, gi]
                rgb = snaps["cap_rgb"][i, gi]
                lw = max(2.0 * caps.radius_m[gi] * pts_per_m, 1.0)
                xyz = ([a[0], b[0]], [a[1], b[1]], [a[2], b[2]])
                ax.plot(*xyz, color=rgb * 0.55, lw=lw + 1.2, solid_capstyle="round", zorder=next(z))
                ax.plot(*xyz, color=rgb, lw=lw, solid_capstyle="round", zorder=next(z))
            else:
                p = sph.pos_m[i, gi]
                d = 2.0 * sph.radius_m[gi] * pts_per_m
                ax.scatter(
                    [p[0]],
                    [p[1]],
                    [p[2]],
                    s=d**2,
                    c=[snaps["sph_rgb"][i, gi]],
                    edgecolors=[snaps["sph_rgb"][i, gi] * 0.55],
                    linewidths=0.6,
                    depthshade=False,
                    zorder=next(z),
                )
        for c in front:
            ax.add_collection3d(
                Poly3DCollection(
                    [c[idx] for idx in faces_idx],
                    facecolor=(0.78, 0.63, 0.44, 0.06),
                    edgecolor=(0.54, 0.42, 0.27, 0.9),
                    lw=0.7,
                    zorder=next(z),
                ),
                axlim_clip=True,
            )
        ax.set_xlim(center[0] - half, center[0] + half)
        ax.set_ylim(center[1] - half, center[1] + half)
        ax.set_zlim(0.0, 2.0 * half)
        ax.set_box_aspect((1, 1, 1), zoom=ZOOM_3D)
        ax.view_init(elev=elev, azim=azim)
        ax.set_axis_off()
        state = "weightless interval" if snaps["wl"][i] else "outside I"
        ax.set_title(
            f"({_letter(i)}) frame {f} · {f / fps:.2f} s · {state}",
            fontsize=8,
            color=C_WEIGHTLESS if snaps["wl"][i] else "#333",
            pad=-4,
        )


def _axis_z(quat_wxyz: np.ndarray) -> np.ndarray:
    from wmlabel.viz.poses import _local_z

    return _local_z(quat_wxyz)


def plot_motion(motion, path: str | Path, title: str | None = None, dpi: int = 150) -> Path:
    """A PNG of an unlabelled motion: joint angles per joint (robot) or joint heights (human), and the
    root height, against time."""
    import matplotlib.pyplot as plt  # noqa: F401  (backend chosen in _figure)

    T, fps = motion.num_frames, motion.fps
    t_end = T / fps
    if hasattr(motion, "dof_pos_rad"):
        values, names, label, cmap = motion.dof_pos_rad.T, list(motion.joint_names), "joint angle (rad)", "RdBu_r"
        root_z = motion.root_pos_m[:, 2]
        lim = float(np.abs(values).max()) or 1.0
        vmin, vmax = -lim, lim
    else:
        values, names, label, cmap = (
            motion.joint_pos_m[:, :, 2].T,
            list(motion.joint_names),
            "joint height (m)",
            "viridis",
        )
        root_z = motion.joint_pos_m[:, 0, 2]
        vmin, vmax = float(values.min()), float(values.max())
    fig, (ax_j, ax_h) = _figure([len(names), 5])
    im = ax_j.imshow(
        values,
        aspect="auto",
        interpolation="nearest",
        cmap=cmap,
        vmin=vmin,
        vmax=vmax,
        extent=(0.0, t_end, len(names) - 0.5, -0.5),
    )
    ax_j.set_yticks(range(len(names)))
    ax_j.set_yticklabels(names, fontsize=7)
    fig.colorbar(im, ax=ax_j, label=label, fraction=0.03, pad=0.01)
    ax_h.plot((np.arange(T) + 0.5) / fps, root_z, color="#333", lw=1.5)
    ax_h.set_ylabel("root height (m)", fontsize=8)
    ax_h.set_xlabel("time (s)")
    ax_h.set_xlim(0.0, t_end)
    ax_h.grid(alpha=0.3)
    fig.suptitle(title or f"{motion.clip_id}: {T} frames at {fps:g} fps (no labels)", fontsize=10)
    return _save(fig, path, dpi)


def plot_file(path: str | Path, out: str | Path, clip: str | None = None, title: str | None = None) -> Path:
    """Plot one clip of a file or dataset directory: labels with :func:`plot_labels`, else the motion."""
    from wmlabel.viz.inputs import load_clip

    inputs = load_clip(path, clip=clip)
    if inputs.labels is not None:
        return plot_labels(inputs.labels, out, title=title)
    return plot_motion(inputs.motion if inputs.motion is not None else inputs.human, out, title=title)
