"""Benchmark: scene inference speed (frames/s) and peak memory on scripted robot motions.

Run: python bench/scene_infer.py
"""

from __future__ import annotations

import resource
import time
import tracemalloc

import numpy as np


def main() -> None:
    from wmlabel.robots import get_profile
    from wmlabel.scene.infer import forward_kinematics, infer_scene
    from wmlabel.testing import scripted

    profile = get_profile("g1_23dof")
    base = scripted.sit_motion(profile, seat_height_m=0.25)
    # a 60 s clip at 50 fps: the sit repeated (stand → sit → stand …)
    reps = 20
    m = base.replace(
        clip_id="sit_x20",
        root_pos_m=np.concatenate([base.root_pos_m, base.root_pos_m[::-1]] * (reps // 2)),
        root_quat_wxyz=np.concatenate([base.root_quat_wxyz, base.root_quat_wxyz[::-1]] * (reps // 2)),
        dof_pos_rad=np.concatenate([base.dof_pos_rad, base.dof_pos_rad[::-1]] * (reps // 2)),
        dof_vel_rad_s=None,
    )
    T = m.num_frames
    infer_scene(base, profile)  # warm-up (model compile, imports)
    tracemalloc.start()
    t0 = time.perf_counter()
    forward_kinematics(m, profile)
    t_fk = time.perf_counter() - t0
    t0 = time.perf_counter()
    scene, report = infer_scene(m, profile)
    t_all = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"clip: {T} frames at {m.fps:g} fps ({T / m.fps:.0f} s), {len(report)} candidates, {len(scene.boxes)} boxes")
    print(f"forward kinematics: {T / t_fk:,.0f} frames/s")
    print(f"infer_scene (FK + rests + fits): {T / t_all:,.0f} frames/s ({t_all:.2f} s)")
    print(f"peak traced memory: {peak / 1e6:.1f} MB; max RSS: {rss_mb:.0f} MB")


if __name__ == "__main__":
    main()
