"""Retarget from global joint positions alone against the full-rotation retarget of the same clips.

Per shared sample (AMASS, CMU BVH, GVHMR): the clip as its reader gives it (rotations and positions, the
project's SMPL skeleton FK for AMASS / GVHMR, BVH FK for CMU) is retargeted with the default solver; then
its joint positions alone are written in each layout preset (``wmlabel.ingest.positions.layout_positions``:
float32, the layout's up axis; ``smpl22`` as a bare ``.npy``, the others as ``.npz`` with ``fps``), read
back through ``read_source`` with ``--layout`` and retargeted the same way. Printed per layout:

* keypoint error (m): the report's (against the clip's own scaled targets), and against the targets of
  the full-rotation clip (the bench's ``gmr_keypoint_error`` definition), with its ratio to the full
  retarget's error (bar: <= 1.2);
* jitter (rad/frame²) against GMR's on that sample (the figure ``docs/retarget.md`` gives; bar: <=),
  flips (bar: 0), fraction of frames with a sole point more than 1 cm under the floor (bar: 0).

    python bench/retarget_positions.py [--layouts smpl22,amp15,...]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))
SHARED = REPO.parent / "shared" / "data"
#: GMR's jitter (rad/frame²) per sample, as docs/retarget.md measures it
GMR_JITTER = {"amass_dmpl_sample.npz": 0.0141, "cmu_131_01.bvh": 0.0048, "gvhmr_tennis_hmr4d_results.pt": 0.0153}
LAYOUT_ORDER = ("smplh", "smplx", "lafan", "mocap", "smpl22", "amp15")


def write_layout_file(human, layout: str, folder: Path) -> Path:
    """The clip's joint positions alone in ``layout``: ``smpl22`` as a bare Y-up ``.npy`` (HumanML3D's
    form), the others as an ``.npz`` with ``global_joint_positions`` and ``fps`` (holosoma's form + a rate)."""
    from wmlabel.ingest.positions import layout_positions

    P = layout_positions(human, layout).astype(np.float32)
    if layout == "smpl22":
        path = folder / f"{human.clip_id}_{layout}.npy"
        np.save(path, P)
    else:
        path = folder / f"{human.clip_id}_{layout}.npz"
        np.savez(path, global_joint_positions=P, fps=np.float64(human.fps))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", default=",".join(LAYOUT_ORDER))
    args = ap.parse_args()
    from retarget import figures, gmr_keypoint_error

    from wmlabel.ingest import read_source
    from wmlabel.ingest.positions import PositionOptions
    from wmlabel.retarget import retarget
    from wmlabel.robots import get_profile

    warnings.simplefilter("ignore")  # the neutral-skeleton notice, once per reader call
    profile = get_profile("g1_23dof")
    header = (
        f"{'clip, input':34s} {'frames':>6s} {'kp err':>7s} {'kp vs full':>10s} {'ratio':>6s} {'jitter':>7s} "
        f"{'GMR jit':>7s} {'flips':>5s} {'sole<-1cm':>9s}"
    )
    print("retarget from joint positions alone vs the full-rotation retarget (default solver, g1_23dof)")
    print(header)
    worst = {"ratio": 0.0, "jitter_over_gmr": 0.0, "flips": 0, "sole": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        for name, gmr_jit in GMR_JITTER.items():
            path = SHARED / name
            if not path.is_file():
                print(f"{name}: not present, skipped")
                continue
            full = read_source(path)[0]
            motion, rep = retarget(full, profile)
            f = figures(profile, motion)
            kp_full = rep["keypoint_error_mean_m"]
            print(
                f"{name[:20] + ', full rotations':34s} {motion.num_frames:6d} {kp_full:7.4f} {kp_full:10.4f} "
                f"{1.0:6.2f} {f['jitter']:7.4f} {gmr_jit:7.4f} {f['flips']:5d} {f['sole']:9.3f}"
            )
            for layout in args.layouts.split(","):
                src = write_layout_file(full, layout, Path(tmp))
                opts = PositionOptions(layout=layout, fps=full.fps)  # --fps: the .npy has no rate
                human = read_source(src, positions=opts)[0]
                m, r = retarget(human, profile)
                f = figures(profile, m)
                kp_x = gmr_keypoint_error(profile, m, full)[0]  # (overall, legs, arms): the overall figure
                ratio = kp_x / kp_full
                print(
                    f"{'  ' + layout + ' (' + src.suffix + ')':34s} {m.num_frames:6d} "
                    f"{r['keypoint_error_mean_m']:7.4f} "
                    f"{kp_x:10.4f} {ratio:6.2f} {f['jitter']:7.4f} {gmr_jit:7.4f} {f['flips']:5d} {f['sole']:9.3f}"
                )
                worst["ratio"] = max(worst["ratio"], ratio)
                worst["jitter_over_gmr"] = max(worst["jitter_over_gmr"], f["jitter"] / gmr_jit)
                worst["flips"] = max(worst["flips"], f["flips"])
                worst["sole"] = max(worst["sole"], f["sole"])
    print(
        f"\nworst over layouts and samples: kp error ratio {worst['ratio']:.2f} (bar 1.2), jitter / GMR's "
        f"{worst['jitter_over_gmr']:.2f} (bar 1.0), flips {worst['flips']} (bar 0), sole < -1 cm "
        f"{worst['sole']:.3f} (bar 0)"
    )


if __name__ == "__main__":
    main()
