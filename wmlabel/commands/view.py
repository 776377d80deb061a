from __future__ import annotations

from pathlib import Path

import typer


def main(
    path: Path = typer.Argument(
        ..., help="A file of any stage (human_motion, robot_motion, labels) or a dataset directory."
    ),
    clip: str | None = typer.Option(
        None, "--clip", help="Clip id to show (needed when the directory holds several clips)."
    ),
    save: Path | None = typer.Option(
        None,
        "--save",
        help="Write the recording to this .rrd file (no display needed); open it later with `rerun FILE`.",
    ),
    spawn: bool = typer.Option(
        False,
        "--spawn",
        help="Open a rerun viewer and stream the clip to it (needs a display; the default when there is one).",
    ),
    prediction: Path | None = typer.Option(
        None,
        "--prediction",
        help="A file with a wm_pred column for this clip: predicted relaxation levels are plotted (and colour the "
        "robot when there are no labels).",
    ),
    compare: Path | None = typer.Option(
        None,
        "--compare",
        help="A human_motion file or directory: the human is drawn beside the robot (offset +1 m in y).",
    ),
) -> None:
    """Show a clip in rerun: robot capsules coloured by label state, scene, contacts, CoM, time series.

    The robot's collision capsules are posed by MuJoCo forward kinematics; each body is blue (active),
    red (weightless) or grey (no labels). Contacts and normals, the CoM and its projection, the
    support polygon, the weightless interval (a lane of the state timeline) and per-joint series of
    wm_target, joint angles and retarget keypoint errors are logged on the `frame` and `time` timelines.
    Use --save out.rrd on a machine without a display.
    """
    from wmlabel.errors import InputError
    from wmlabel.log import warn
    from wmlabel.viz.inputs import load_clip
    from wmlabel.viz.rerun import spawn_viewer, write_rrd

    if save is not None and spawn:
        raise InputError("choose one of --save and --spawn")
    if save is None:
        # no option: open a viewer where there is a display, else say how to work headless
        if not _has_display():
            raise InputError(
                "no display to open a viewer on: give --save out.rrd and open the file where there is one (rerun "
                "out.rrd)"
            )
        spawn = True
    if save is not None and save.suffix != ".rrd":
        raise InputError("the recording must be written to a .rrd file", save)
    inputs = load_clip(path, clip=clip, compare=compare, prediction=prediction)
    for note in inputs.notes:
        warn(note)
    if save is not None:
        out = write_rrd(inputs, save)
        typer.echo(
            f"wrote {out} (clip '{inputs.clip_id}', {inputs.num_frames} frames, {inputs.kind}); open it with: rerun "
            f"{out}"
        )
    else:
        spawn_viewer(inputs)


def _has_display() -> bool:
    import os
    import sys

    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
