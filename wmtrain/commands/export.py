from __future__ import annotations

from pathlib import Path

import typer


def main(
    checkpoint: Path = typer.Argument(..., help="A WM checkpoint (RUN_DIR/best.pt or last.pt)."),
    format: str = typer.Option(..., "--format", help="torchscript or onnx."),
    out: Path | None = typer.Option(
        None, "--out", help="Output file (default: next to the checkpoint, best.pt -> best.ts.pt / best.onnx)."
    ),
) -> None:
    """Export a WM checkpoint as TorchScript or ONNX (runs without this package)."""
    from wmtrain.wm.export import export_model

    path = export_model(checkpoint, format, out)
    typer.echo(f"{path}  (metadata: {path.with_suffix(path.suffix + '.json')})")
