from __future__ import annotations

from pathlib import Path

import typer


def main(
    checkpoint: Path = typer.Argument(..., help="A WM checkpoint (RUN_DIR/best.pt or last.pt)."),
    dataset_dir: Path = typer.Argument(..., help="Directory of labels Parquet files."),
    out: Path = typer.Option(..., "--out", help="Where to write <clip_id>.wm_pred.parquet (may be DATASET_DIR itself)."),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda."),
    plot: bool = typer.Option(False, "--plot", help="Also write _reports/<clip_id>.wm_pred.png (predicted vs target w) under --out."),
) -> None:
    """Predict per-frame relaxation levels w for every labels clip (wm_prediction Parquet)."""
    import numpy as np
    from rich.console import Console

    from wmlabel.cliutil import print_table
    from wmlabel.motion import load_labels
    from wmtrain.wm.checkpoint import load_bundle
    from wmtrain.wm.fit import _resolve_device
    from wmtrain.wm.metrics import interval_iou
    from wmtrain.wm.predict import load_prediction, predict_dataset

    console = Console(stderr=True)
    _resolve_device(device)
    bundle = load_bundle(checkpoint, device)
    written, errors = predict_dataset(bundle, dataset_dir, out, device)
    rows = []
    from wmlabel import dataset as wds

    labels_by_clip = {}
    for f in wds.iter_parquet_files([dataset_dir]):
        try:
            if wds.read_metadata(f).get("schema") == "labels":
                labels_by_clip[wds.read_metadata(f)["clip_id"]] = f
        except Exception:
            pass
    for path in written:
        w, md = load_prediction(path)
        lab = load_labels(labels_by_clip[md["clip_id"]])
        rows.append((md["clip_id"], len(w), f"{md['fps']:g}", float(np.mean(w < 0.5)), interval_iou(w, lab.wm_target), str(path)))
        if plot:
            from wmtrain.wm.plot import plot_levels

            plot_levels(Path(out) / "_reports" / f"{path.name.removesuffix('.parquet')}.png", lab.motion.time_s, w, lab.wm_target, bundle.joint_names, title=f"{md['clip_id']} ({checkpoint.name})")
    print_table("WM predictions", ["clip", "frames", "fps", "weightless share", "interval IoU vs labels", "file"], rows)
    for e in errors:
        console.print(f"error: {e}", highlight=False)
    if errors:
        raise typer.Exit(1)
