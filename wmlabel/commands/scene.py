from __future__ import annotations

from pathlib import Path

import typer


def main(
    action: str = typer.Argument(
        ...,
        help="show: print the scene's boxes; write: save it as a TOML/JSON scene file; infer: fit a scene to the "
        "robot motion(s) SPEC (--out scene.toml or a directory).",
    ),
    spec: str = typer.Argument(
        ...,
        help="Preset spec (chair:seat_height_m=0.3, bed:incline_deg=45, wall:distance_m=0.35,side=left, flat), scene "
        "file or mesh file (room.obj:up=y).",
    ),
    out: Path | None = typer.Option(None, "--out", help="For write: the .toml or .json file to write."),
) -> None:
    """Show a scene (preset, scene file or mesh approximated by boxes) or write it to a scene file."""
    from wmlabel.errors import InputError
    from wmlabel.scene.io import load_scene, save_scene
    from wmlabel.tables import print_table

    if action == "infer":  # SPEC = robot_motion file(s) or a directory, fitted by commands/scene_infer.py
        from wmlabel.commands.scene_infer import infer_files

        if out is None:
            raise InputError("infer needs --out scene.toml (one clip) or a directory")
        if infer_files([Path(spec)], out):
            raise typer.Exit(1)
        return
    if action not in ("show", "write"):
        raise InputError(f"unknown action '{action}' (show or write)")
    scene = load_scene(spec)
    if action == "write":
        if out is None:
            raise InputError("write needs --out FILE.toml (or .json)")
        save_scene(scene, out)
        typer.echo(f"wrote {out} ({len(scene.boxes)} boxes, frame {scene.frame})")
        return
    rows = [
        (b.name, b.kind, _v(b.center_m), _v(b.half_size_m), _v(b.quat_wxyz), f"{b.top_height_m():.3f}")
        for b in scene.boxes
    ]
    print_table(
        f"scene '{scene.name}' (frame {scene.frame}, ground {'yes' if scene.ground else 'no'}, friction "
        f"{scene.friction:g})",
        ["box", "kind", "center_m", "half_size_m", "quat_wxyz", "top_m"],
        rows,
    )


def _v(values) -> str:
    return "[" + ", ".join(f"{v:+.3f}" for v in values) + "]"
