"""PNG of predicted vs target relaxation levels w over time (like the paper's WM-output figure)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from wmlabel.dataset import atomic_write_bytes
from wmtrain.windows import interval_segments


def plot_levels(
    path: str | Path,
    time_s: np.ndarray,
    pred: np.ndarray,
    target: np.ndarray | None,
    joint_names: list[str],
    title: str = "",
    max_joints: int = 8,
) -> Path:
    """Write a PNG: top, w_t,i of the joints that relax (target or prediction below 0.5 somewhere),
    prediction solid and target dashed, the target's weightless interval shaded; bottom, a heat map
    of the predicted w for all K joints (white 1 = active, dark 0 = weightless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pred = np.asarray(pred)
    relax = (pred < 0.5).any(axis=0)
    if target is not None:
        relax |= (np.asarray(target) < 0.5).any(axis=0)
    joints = np.flatnonzero(relax)[:max_joints]
    if len(joints) == 0:
        joints = np.argsort(pred.min(axis=0))[: min(3, pred.shape[1])]

    fig, (ax, hm) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, gridspec_kw={"height_ratios": [2, 1.3]})
    colors = plt.cm.tab10(np.linspace(0, 1, 10))
    if target is not None:
        for a, b in interval_segments((np.asarray(target) < 0.5).any(axis=1)):
            ax.axvspan(time_s[a], time_s[b], color="0.9", zorder=0)
    for n, j in enumerate(joints):
        ax.plot(time_s, pred[:, j], color=colors[n % 10], lw=1.8, label=joint_names[j])
        if target is not None:
            ax.plot(time_s, np.asarray(target)[:, j], color=colors[n % 10], lw=1.0, ls="--")
    dt = (time_s[1] - time_s[0]) if len(time_s) > 1 else 1.0
    ax.set_xlim(time_s[0], time_s[-1] + dt)
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("relaxation level w (1 active, 0 weightless)")
    ax.set_title(title or "WM network: predicted (solid) vs target (dashed) w")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    ax.grid(alpha=0.3)
    im = hm.imshow(
        pred.T,
        aspect="auto",
        cmap="magma",
        vmin=0,
        vmax=1,
        extent=(time_s[0], time_s[-1] + dt, pred.shape[1] - 0.5, -0.5),
        interpolation="nearest",
    )
    hm.set_yticks(range(len(joint_names)))
    hm.set_yticklabels(joint_names, fontsize=5)
    hm.set_xlabel("time (s)")
    fig.colorbar(im, ax=hm, fraction=0.02, pad=0.01)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)
