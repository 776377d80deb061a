from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer


def main(
    paths: List[Path] = typer.Argument(..., help="robot_motion (or labels) Parquet files or dataset directories."),
    scene: Optional[str] = typer.Option(None, "--scene", help="Preset spec (chair:seat_height_m=0.3, bed:incline_deg=45, wall:distance_m=0.35,side=left, flat) or a scene/mesh file, or 'infer' (fit seat/back/wall boxes to where each clip rests; docs/scene_inference.md). Default: the scene stored in each input's metadata."),
    out: Path = typer.Option(..., "--out", help="Output dataset directory for the labels files."),
    support_rule: str = typer.Option("load", "--support-rule", help="load: a foot counts only when it bears load (quasi-static balance); contact: every contact counts."),
    contact_distance_m: float = typer.Option(0.02, "--contact-distance-m", help="Contact when a robot geom is within this distance of the scene (m)."),
    min_contact_duration_s: float = typer.Option(0.1, "--min-contact-duration-s", help="Contact runs and gaps shorter than this are removed (s)."),
    load_share_threshold: Optional[float] = typer.Option(None, "--load-share-threshold", help="Load rule: a foot supports above this share of the vertical load. Default: its own leg's mass share + 0.10 (G1: 0.316)."),
    support_tolerance_m: float = typer.Option(0.01, "--support-tolerance-m", help="P(t) within this distance outside S(t) still counts as inside (m)."),
    robot: str = typer.Option("g1_23dof", "--robot", help="Robot profile the inputs must be for."),
) -> None:
    """Label weightless intervals and weightless joints (the paper's auto-labelling) in robot motions."""
    import json

    from wmlabel import dataset as wds
    from wmlabel.annotate import AnnotateConfig, annotate
    from wmlabel.annotate.contacts import ContactReplay
    from wmlabel.cliutil import print_table, progress
    from wmlabel.errors import InputError, WeightlessError
    from wmlabel.motion import check_robot, load_robot_motion, save_labels
    from wmlabel.robots import get_profile
    from wmlabel.scene.io import load_scene
    from wmlabel.scene.model import Scene

    profile = get_profile(robot)
    cfg = AnnotateConfig(contact_distance_m=contact_distance_m, min_contact_duration_s=min_contact_duration_s, support_rule=support_rule, load_share_threshold=load_share_threshold, support_tolerance_m=support_tolerance_m)
    infer = scene is not None and scene.strip().lower() == "infer"  # [scene-infer hook] per-clip inferred scene
    given_scene = load_scene(scene) if scene is not None and not infer else None  # bad scene: one-line error, nothing written
    files = list(wds.iter_parquet_files(paths))
    if not files:
        raise InputError("no Parquet files found in the inputs")
    out_resolved = out.resolve()
    # pre-flight: metadata of every file (cheap), so mismatches are reported before any work
    good: list[Path] = []
    bad = 0
    for f in files:
        try:
            md = wds.read_metadata(f)
            if md.get("schema") not in ("robot_motion", "labels"):
                raise InputError(f"is a '{md.get('schema')}' file, annotate needs robot_motion", f)
            check_robot(md, profile, f)
            if given_scene is None and not infer and not md.get("scene"):
                raise InputError("has no scene in its metadata: pass --scene", f)
            if f.resolve().parent == out_resolved:
                raise InputError("is inside the output directory; choose another --out", f)
            good.append(f)
        except WeightlessError as exc:
            bad += 1
            typer.echo(f"error: {exc}", err=True)
    replays: dict[int, ContactReplay] = {}
    rows = []
    summaries = []
    for f in progress(good, total=len(good), description="annotate"):
        try:
            motion = load_robot_motion(f)
            check_robot(motion.metadata, profile, f)
            sc = given_scene if given_scene is not None else Scene.from_dict(motion.metadata["scene"]) if not infer else None
            if infer:  # [scene-infer hook] fit the scene to the clip; candidates go to _reports/<clip>.scene_infer.json
                from wmlabel.scene.infer import infer_scene

                sc, infer_report = infer_scene(motion, profile)
                wds.atomic_write_text(out / "_reports" / f"{motion.clip_id}.scene_infer.json", json.dumps({"input": str(f), "candidates": infer_report}, indent=2) + "\n")
            replay = None
            if sc.frame == "robot":
                replay = replays.get(id(sc))
                if replay is None:
                    replay = replays.setdefault(id(sc), ContactReplay(profile, sc, cfg.contact_distance_m))
            labels = annotate(motion, profile, sc, cfg, replay=replay)
            path = save_labels(labels, wds.clip_path(out, motion.clip_id))
            s = labels.metadata["summary"]
            summaries.append({**s, "file": str(path), "input": str(f)})
            rows.append((s["clip_id"], s["num_frames"], _fmt(s["interval_start_frame"], s["interval_start_s"]), _fmt(s["interval_end_frame"], s["interval_end_s"]), len(s["segments"]), f"{100 * s['weightless_fraction']:.1f}", ", ".join(s["contact_bodies"]) or "-", ", ".join(s["joints_ever_weightless"]) or "-"))
        except WeightlessError as exc:
            bad += 1
            typer.echo(f"error: {exc}", err=True)
    if rows:
        print_table(f"annotate ({cfg.support_rule} rule, {cfg.contact_distance_m:g} m) → {out}", ["clip", "frames", "start frame (s)", "end frame (s)", "segments", "weightless %", "contact bodies", "joints ever weightless"], rows)
        wds.atomic_write_text(out / "_reports" / "annotate.summary.json", json.dumps({"params": cfg.to_dict(), "clips": summaries}, indent=2) + "\n")
    if bad:
        typer.echo(f"{bad} of {len(files)} file(s) failed; {len(rows)} written", err=True)
        raise typer.Exit(1)


def _fmt(frame, seconds) -> str:
    return "-" if frame is None else f"{frame} ({seconds:.2f})"
