"""Command-line options shared by the commands that read motion sources (``wmlabel ingest``, ``wmlabel retarget``):
defined once so that both spell, default and document them the same. Typer reads an option's metadata per command,
so one ``typer.Option`` serves several signatures."""

from __future__ import annotations

import typer

BODY_MODEL_DIR = typer.Option(
    None, "--body-model-dir", help="Folder with SMPL/SMPL-H/SMPL-X model files (else the neutral skeleton)."
)
HEIGHT_M = typer.Option(None, "--height-m", help="Subject stature in metres (overrides the estimate).")
LAYOUT = typer.Option(
    None, "--layout", help="Joint order of joint-position files: smplh, smplx, lafan, mocap, smpl22, amp15."
)
UP_AXIS = typer.Option(
    None, "--up-axis", help="Up axis (z or y) of joint-position files that store none (default: the layout's)."
)
UNITS = typer.Option(None, "--units", help="Units (m, cm, mm) of joint-position files that store none (default: m).")
