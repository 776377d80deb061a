"""`wmlabel run` at dataset scale: source frames/s per core per stage and for the whole run, peak memory per
worker, 1 → 2 worker scaling, and the projection to all of AMASS (17 M frames) on one 16-core machine.

The dataset (default >= 200,000 frames) is an AMASS-style tree ``dataset/subjNN/<trial>_poses.npz`` with a
``shape.npz`` (betas, gender) in every subject folder and trial names that recur across subjects, built from
the shared samples that carry SMPL parameters (the AMASS sample at 120 fps, the GVHMR tennis sample at 30 fps,
turned to AMASS's Z-up layout): each clip is the source mirrored or not, time-warped by a factor in 0.8–1.25
(slerp per joint), and tiled forward / backward (a ping-pong, so pose and position stay continuous) to
3,000–7,000 frames. Every stage runs at the source rate (no ``fps`` in ``[stages.retarget]``).

Each configuration runs in a fresh process (``--child``), so its peak memory is its own: one worker runs in
that process (peak = the process), two workers are pool processes (peak = the largest child). Memory per
worker independent of the dataset size is checked by a second 2-worker run on a quarter of the subjects.

Stage frames/s per core = source frames / the stage's worker CPU seconds (summed over workers); the whole run
per core = source frames / every CPU second of the run (parent and workers). CPU time, unlike wall time, does
not count the time other work on a shared machine takes the core; the wall-time scaling 1 → 2 workers is
printed too and is only meaningful with two free cores (the load average is printed beside each run).

    python bench/pipeline.py [--frames N] [--keep DIR]
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
SHARED = REPO.parent / "shared" / "data"
AMASS_FRAMES = 17_000_000
CORES = 16

# SMPL body joints (after the pelvis) and their mirror images, for mirroring a pose left <-> right
_SMPL = (
    "left_hip right_hip spine1 left_knee right_knee spine2 left_ankle right_ankle spine3 left_foot right_foot neck "
    "left_collar right_collar head left_shoulder right_shoulder left_elbow right_elbow left_wrist right_wrist"
).split()
_MIRROR = [_SMPL.index(n.replace("left", "#").replace("right", "left").replace("#", "right")) for n in _SMPL]


def sources() -> list[dict]:
    """The shared samples with SMPL parameters, as AMASS Z-up fields: root_orient, pose_body (T, 63), trans, fps."""
    from wmlabel import rotations as rot
    from wmlabel.ingest.skeleton import Y_UP_TO_Z_UP, neutral_skeleton
    from wmlabel.safe_load import load_npz, load_torch

    out = []
    amass = SHARED / "amass_dmpl_sample.npz"
    if amass.is_file():
        d, _ = load_npz(amass, plain_fields=("poses", "trans", "mocap_framerate"))
        out.append(
            {
                "name": "amass",
                "root_orient": d["poses"][:, :3],
                "pose_body": d["poses"][:, 3:66],
                "trans": d["trans"],
                "fps": float(d["mocap_framerate"]),
            }
        )
    gvhmr = SHARED / "gvhmr_tennis_hmr4d_results.pt"
    if gvhmr.is_file():
        g = {k: np.asarray(v.numpy(), np.float64) for k, v in load_torch(gvhmr)["smpl_params_global"].items()}
        T = len(g["global_orient"])
        # y-up → Z-up: root R' = W R; pelvis = J0 + t, so t' = W (J0 + t) − J0
        j0 = neutral_skeleton().rest_joints_m[0]
        qw = np.broadcast_to(rot.quat_from_matrix(Y_UP_TO_Z_UP), (T, 4))
        root = rot.quat_to_rotvec(rot.quat_mul(qw, rot.quat_from_rotvec(g["global_orient"].reshape(T, 3))))
        out.append(
            {
                "name": "tennis",
                "root_orient": root,
                "pose_body": g["body_pose"].reshape(T, 63),
                "trans": (g["transl"].reshape(T, 3) + j0) @ Y_UP_TO_Z_UP.T - j0,
                "fps": 30.0,
            }
        )
    return out


def _mirror(src: dict) -> dict:
    """The clip mirrored left <-> right: world y negated, body joints swapped with their mirror images and their
    rotations mirrored (SMPL's x axis is the body's left: (rx, ry, rz) → (rx, −ry, −rz))."""
    from wmlabel import rotations as rot

    M = np.diag([1.0, -1.0, 1.0])  # world mirror (Z-up, across the x-z plane)
    B = np.diag([-1.0, 1.0, 1.0])  # body mirror (SMPL frame, across its y-z plane)
    root = rot.quat_to_rotvec(rot.quat_from_matrix(M @ rot.matrix_from_rotvec(src["root_orient"]) @ B))
    pose = src["pose_body"].reshape(-1, 21, 3)[:, _MIRROR] * np.array([1.0, -1.0, -1.0])
    return src | {"root_orient": root, "pose_body": pose.reshape(-1, 63), "trans": src["trans"] @ M}


def _time_warp(src: dict, factor: float) -> dict:
    """Played ``factor`` times as fast at the same frame rate (slerp per joint, linear translation)."""
    from wmlabel import rotations as rot

    T = len(src["trans"])
    t_new = np.arange(0.0, T - 1, factor)
    aa = np.concatenate([src["root_orient"][:, None], src["pose_body"].reshape(T, 21, 3)], axis=1)  # (T, 22, 3)
    t_old = np.arange(T, dtype=float)
    out = np.stack(
        [rot.quat_to_rotvec(rot.slerp_wxyz(t_old, rot.quat_from_rotvec(aa[:, j]), t_new)) for j in range(22)], axis=1
    )
    trans = np.stack([np.interp(t_new, np.arange(T), src["trans"][:, k]) for k in range(3)], axis=1)
    return src | {"root_orient": out[:, 0], "pose_body": out[:, 1:].reshape(len(t_new), 63), "trans": trans}


def _tile(src: dict, frames: int) -> dict:
    """Forward, backward, forward, … until ``frames`` frames (continuous pose and position)."""
    T = len(src["trans"])
    idx = np.arange(frames) % (2 * T - 2)
    idx = np.where(idx < T, idx, 2 * T - 2 - idx)
    return src | {k: src[k][idx] for k in ("root_orient", "pose_body", "trans")}


def build_dataset(root: Path, total_frames: int, seed: int = 0) -> tuple[int, int]:
    """The AMASS-style tree under ``root / "dataset"``; → (clips, source frames)."""
    rng = np.random.default_rng(seed)
    srcs = sources()
    if not srcs:
        raise SystemExit(f"no shared samples with SMPL parameters under {SHARED}")
    trials = ("walk_01", "squat_02", "reach_03", "turn_04", "swing_05")
    n = frames = subject = 0
    while frames < total_frames:
        d = root / "dataset" / f"subj{subject:02d}"
        d.mkdir(parents=True, exist_ok=True)
        np.savez(d / "shape.npz", betas=np.zeros(16), gender=np.array("neutral"))
        for trial in trials:
            if frames >= total_frames:
                break
            src = srcs[n % len(srcs)]
            clip = _mirror(src) if rng.random() < 0.5 else src
            clip = _time_warp(clip, float(rng.uniform(0.8, 1.25)))
            clip = _tile(clip, int(min(rng.integers(3000, 7001), max(total_frames - frames, 200))))
            np.savez(
                d / f"{trial}_poses.npz",
                root_orient=clip["root_orient"],
                pose_body=clip["pose_body"],
                trans=clip["trans"],
                mocap_framerate=np.array(clip["fps"]),
                betas=np.zeros(16),
                gender=np.array("neutral"),
            )
            n += 1
            frames += len(clip["trans"])
        subject += 1
    return n, frames


PIPELINE = """name = "bench"
robot = "g1_23dof"
output = "{out}"
[inputs]
paths = [{paths}]
[stages.retarget]
[stages.smooth]
[stages.annotate]
support_rule = "load"
"""


def child(args: list[str]) -> None:
    """One configuration in this process: run the pipeline, print its figures as one JSON line."""
    from wmlabel.pipeline import load_pipeline, run_pipeline

    toml, workers = Path(args[0]), int(args[1])
    t0 = time.perf_counter()
    summary = run_pipeline(load_pipeline(toml), workers=workers, show_progress=False)
    wall = time.perf_counter() - t0
    self_ru, kids_ru = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    me, kids = self_ru.ru_maxrss / 1024.0, kids_ru.ru_maxrss / 1024.0
    print(
        json.dumps(
            {
                "workers": workers,
                "wall_s": wall,
                "stage_s": summary.stage_time_s(),
                "stage_cpu_s": summary.stage_cpu_s(),
                # every CPU second of the run: this process (the parent; with one worker, the worker too) and
                # its pool workers
                "cpu_s": self_ru.ru_utime + self_ru.ru_stime + kids_ru.ru_utime + kids_ru.ru_stime,
                "clips": len(summary.clips),
                "skipped_inputs": len(summary.skipped_inputs),
                "errors": summary.errors[:3],
                "peak_worker_mb": me if workers == 1 else kids,
                "parent_mb": me,
            }
        )
    )


def _run(toml: Path, workers: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1")
    p = subprocess.run(
        [sys.executable, __file__, "--child", str(toml), str(workers)], capture_output=True, text=True, env=env
    )
    if p.returncode != 0:
        raise SystemExit(f"child run failed ({workers} workers):\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def _source_frames(files: list[Path]) -> int:
    return sum(len(np.load(f)["trans"]) for f in files)


def main() -> None:
    if "--child" in sys.argv:
        child(sys.argv[sys.argv.index("--child") + 1 :])
        return
    total = int(sys.argv[sys.argv.index("--frames") + 1]) if "--frames" in sys.argv else 200_000
    root = Path(sys.argv[sys.argv.index("--keep") + 1]) if "--keep" in sys.argv else Path(tempfile.mkdtemp())
    t0 = time.perf_counter()
    clips, frames = build_dataset(root, total)
    subjects = sorted((root / "dataset").iterdir())
    print(
        f"dataset: {clips} clips, {frames} source frames, {len(subjects)} subjects (each with shape.npz), "
        f"built in {time.perf_counter() - t0:.0f} s under {root / 'dataset'}"
    )
    runs = []
    quarter = subjects[: max(1, len(subjects) // 4)]
    configs = (("full", [root / "dataset"], 1), ("full", [root / "dataset"], 2), ("quarter", quarter, 2))
    for label, dirs, workers in configs:
        out = root / f"out_{label}_{workers}"
        toml = root / f"{label}_{workers}.toml"
        toml.write_text(PIPELINE.format(out=out, paths=", ".join(f'"{d}"' for d in dirs)))
        n = frames if label == "full" else _source_frames([f for d in dirs for f in d.glob("*_poses.npz")])
        r = _run(toml, workers) | {"label": label, "frames": n}
        if r["errors"]:
            print(f"  errors: {r['errors']}")
        runs.append(r)
        st = r["stage_cpu_s"]
        per_stage = "  ".join(f"{s} {n / max(t, 1e-9):6.0f}" for s, t in st.items())
        print(
            f"{label:7s} {workers} worker(s): {r['clips']} clips, {n} frames, {r['skipped_inputs']} shape.npz skipped, "
            f"wall {r['wall_s']:.0f} s, CPU {r['cpu_s']:.0f} s; source frames/s per core (CPU time): whole run "
            f"{n / r['cpu_s']:6.0f}, all stages {n / max(sum(st.values()), 1e-9):6.0f}, per stage: {per_stage}; "
            f"per core by wall time {n / (r['wall_s'] * workers):6.0f}; peak memory per worker "
            f"{r['peak_worker_mb']:.0f} MB (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)",
            flush=True,
        )
    one, two, small = runs
    wall_scaling = (two["frames"] / two["wall_s"]) / (one["frames"] / one["wall_s"])
    cpu_scaling = 2.0 * (two["frames"] / two["cpu_s"]) / (one["frames"] / one["cpu_s"])
    print(
        f"1 -> 2 workers: {wall_scaling:.2f}x by wall time (wall {one['wall_s']:.0f} s -> {two['wall_s']:.0f} s; "
        f"needs two free cores), {cpu_scaling:.2f}x by CPU time (2 x the per-core rate ratio: what two free cores give)"
    )
    print(
        f"peak memory per worker: {two['peak_worker_mb']:.0f} MB on {two['frames']} frames, "
        f"{small['peak_worker_mb']:.0f} MB on {small['frames']} frames (a quarter of the subjects)"
    )
    per_core = two["frames"] / two["cpu_s"]
    print(
        f"projection: {AMASS_FRAMES / 1e6:.0f} M source frames on {CORES} cores at {per_core:.0f} source frames/s per "
        f"core (the 2-worker run's CPU rate, scaling as from 1 to 2 workers) = "
        f"{AMASS_FRAMES / (per_core * CORES) / 60.0:.0f} min"
    )


if __name__ == "__main__":
    main()
