"""Static figures (matplotlib, no display needed) of labels and motions, for reports and READMEs.

:func:`plot_labels` draws, against time: the weightless interval I, whether P(t) is in S(t), each
joint's state (active / weightless, with A(t) shown faintly outside the interval, where the WM target
is 1 for every joint), the contact bodies (supporting or not), and the CoM and root heights.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from wmlabel.dataset import atomic_write_bytes
from wmlabel.viz import default_file_mode
from wmlabel.viz.poses import intervals
from wmlabel.viz.snapshots import draw_snapshots, letter, snapshot_data, snapshot_frames
from wmlabel.viz.style import (
    C_ACTIVE,
    C_ACTIVE_FAINT,
    C_CONTACT,
    C_INTERVAL,
    C_NONE,
    C_SUPPORT,
    C_WEIGHTLESS,
    C_WEIGHTLESS_FAINT,
)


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
    m = labels.motion
    T, fps = m.num_frames, m.fps
    names = list(m.joint_names)
    wl = np.asarray(labels.weightless_interval, dtype=bool)
    code, row_groups, row_names = _joint_codes(labels)
    contact_bodies, ccode = _contact_codes(labels)
    ratios = [2, len(names), max(len(contact_bodies), 1), 5]
    snaps = snapshot_data(labels, profile, snapshot_count) if poses and T else None
    plt = _pyplot()
    lanes_h = _lanes_height_in(ratios)
    snap_h = 2.6 if snaps else 0.0
    fig = plt.figure(figsize=(11.0, lanes_h + snap_h), layout="constrained")
    if snaps:
        top_fig, lane_fig = fig.subfigures(2, 1, height_ratios=[snap_h, lanes_h])
        draw_snapshots(top_fig, snaps, fps)
    else:
        lane_fig = fig
    ax_state, ax_joint, ax_contact, ax_h = _lane_axes(lane_fig, ratios)
    state_code = np.stack([wl.astype(np.int64), 2 + np.asarray(labels.com_in_support, dtype=np.int64)])
    _draw_state_lanes(
        (ax_state, ax_joint, ax_contact), T / fps, state_code, code, row_groups, row_names, ccode, contact_bodies
    )
    spans = [(a / fps, b / fps) for a, b in intervals(wl)]
    _draw_heights(ax_h, labels, spans, snaps["frames"] if snaps else [])
    for ax in (ax_state, ax_joint, ax_contact):
        for a, b in spans:
            for x in (a, b):
                ax.axvline(x, color="#222", lw=0.8, ls="--", alpha=0.7)
    top = ax_state.secondary_xaxis("top", functions=(lambda s: s * fps, lambda f: f / fps))
    top.set_xlabel("frame", fontsize=8)
    top.tick_params(labelsize=7)
    _legends(lane_fig, ax_h)
    if title is None:
        when = ", ".join(f"{a:.2f}–{b:.2f} s" for a, b in spans) or "none"
        scene = (labels.metadata.get("scene") or {}).get("name")
        where = f" ({scene})" if scene else ""
        title = f"{m.clip_id}{where}: weightless interval {when}  ·  {len(names)} joints, {T} frames at {fps:g} fps"
    fig.suptitle(title, fontsize=10)
    return _save(fig, path, dpi)


def _joint_codes(labels) -> tuple[np.ndarray, list[str], list[str]]:
    """(J, T) per-joint state code — 0 active in I, 1 weightless (target 0), 2 in A(t) outside I, 3 not in A(t)
    outside I — with rows grouped (legs, waist, arms; profile order within a group), each row's group and name."""
    names = list(labels.motion.joint_names)
    wl = np.asarray(labels.weightless_interval, dtype=bool)
    active = np.asarray(labels.joint_active, dtype=bool)
    target = np.asarray(labels.wm_target, dtype=np.float64)
    code = np.where(wl[:, None], np.where(target < 0.5, 1, 0), np.where(active, 2, 3)).T
    groups = [_group_of(n) for n in names]
    order_keys = ["left leg", "right leg", "waist", "left arm", "right arm", "other"]
    order = sorted(
        range(len(names)),
        key=lambda k: (order_keys.index(groups[k]) if groups[k] in order_keys else len(order_keys), k),
    )
    return code[order], [groups[k] for k in order], [names[k] for k in order]


def _contact_codes(labels) -> tuple[list[str], np.ndarray]:
    """The bodies ever in contact (feet first) and their (B, T) code: 0 none, 1 contact, 2 supporting contact."""
    T = labels.num_frames
    contact_bodies = sorted(
        {b for f in labels.contact_bodies for b in f}, key=lambda b: (("ankle" not in b and "foot" not in b), b)
    )
    supp = [set(s) for s in labels.supporting_bodies]
    cont = [set(c) for c in labels.contact_bodies]
    ccode = np.array(
        [[2 if b in supp[t] else 1 if b in cont[t] else 0 for t in range(T)] for b in contact_bodies], dtype=np.int64
    ).reshape(len(contact_bodies), T)
    return contact_bodies, ccode


def _draw_state_lanes(axes, t_end, state_code, code, row_groups, row_names, ccode, contact_bodies) -> None:
    """The interval / support lane, the joint-state lane (white lines between groups) and the contact lane."""
    ax_state, ax_joint, ax_contact = axes
    _rows(ax_state, state_code, [C_NONE, C_INTERVAL, C_CONTACT, C_SUPPORT], t_end, ["interval I", "P(t) ∈ S(t)"])
    _rows(ax_joint, code, [C_ACTIVE, C_WEIGHTLESS, C_ACTIVE_FAINT, C_WEIGHTLESS_FAINT], t_end, row_names)
    for r in range(1, len(row_groups)):
        if row_groups[r] != row_groups[r - 1]:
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
    for ax in axes:
        ax.tick_params(axis="x", length=0)


def _draw_heights(ax_h, labels, spans_s, snapshot_frames_: list[int]) -> None:
    """CoM and root height over time, the interval shaded, the snapshot frames marked a, b, c, ..."""
    m = labels.motion
    T, fps = m.num_frames, m.fps
    t = (np.arange(T) + 0.5) / fps
    ax_h.plot(t, labels.com_pos_m[:, 2], color="#333", lw=1.6, label="CoM height")
    ax_h.plot(t, m.root_pos_m[:, 2], color="#888", lw=1.2, ls="-.", label="root height")
    ax_h.set_ylabel("height (m)", fontsize=8)
    ax_h.set_xlabel("time (s)")
    ax_h.set_xlim(0.0, T / fps)
    ax_h.grid(alpha=0.3)
    for s in ("top", "right"):
        ax_h.spines[s].set_visible(False)
    _shade([ax_h], spans_s, label=True)
    for i, f in enumerate(snapshot_frames_):
        x = (f + 0.5) / fps
        ax_h.axvline(x, color="#555", lw=0.6, ls=":")
        ax_h.annotate(
            letter(i),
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


def _legends(lane_fig, ax_h) -> None:
    """The heights' legend in their lane, the colour legend under the lanes."""
    from matplotlib.patches import Patch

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
    shown = inputs.labels.motion if inputs.labels is not None else inputs.motion or inputs.human
    if shown is not None and shown.num_frames < 1:
        from wmlabel.errors import InputError

        raise InputError(f"clip '{shown.clip_id}' has no frames: nothing to plot", path)
    if inputs.labels is not None:
        return plot_labels(inputs.labels, out, title=title)
    return plot_motion(inputs.motion if inputs.motion is not None else inputs.human, out, title=title)


__all__ = ["plot_file", "plot_labels", "plot_motion", "snapshot_frames"]
