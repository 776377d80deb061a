from __future__ import annotations

from pathlib import Path

import typer


def main(
    checkpoint: Path = typer.Argument(..., help="A WM checkpoint (RUN_DIR/best.pt or last.pt)."),
    dataset_dir: Path = typer.Argument(..., help="Directory of labels Parquet files."),
    out: Path = typer.Option(
        ...,
        "--out",
        help="Folder for <clip_id>.wm_pred.parquet; not DATASET_DIR or a folder "
        "inside it (the labels must stay readable as one table).",
    ),
    device: str = typer.Option("cpu", "--device", help="cpu or cuda."),
    plot: bool = typer.Option(
        False, "--plot", help="Also write _reports/<clip_id>.wm_pred.png (predicted vs target w) under --out."
    ),
) -> None:
    """Predict per-frame relaxation levels w for every labels clip (wm_prediction Parquet)."""
    import numpy as np

    from wmlabel import dataset as wds
    from wmlabel.cliutil import print_table
    from wmlabel.motion import load_labels
    from wmlabel.stages.output import check_out_path
    from wmtrain.wm.checkpoint import load_bundle
    from wmtrain.wm.config import resolve_device
    from wmtrain.wm.metrics import interval_iou
    from wmtrain.wm.predict import check_out_dir, load_prediction, predict_dataset

    resolve_device(device)
    check_out_path(out)
    check_out_dir(dataset_dir, out)
    bundle = load_bundle(checkpoint, device)
    written, errors = predict_dataset(bundle, dataset_dir, out, device)
    rows = []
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
        rows.append(
            (
                md["clip_id"],
                len(w),
                f"{md['fps']:g}",
                float(np.mean(w < 0.5)),
                interval_iou(w, lab.wm_target),
                str(path),
            )
        )
        if plot:
            from wmtrain.wm.plot import plot_levels

            plot_levels(
                Path(out) / "_reports" / f"{path.name.removesuffix('.parquet')}.png",
                lab.motion.time_s,
                w,
                lab.wm_target,
                bundle.joint_names,
                title=f"{md['clip_id']} ({checkpoint.name})",
            )
    print_table("WM predictions", ["clip", "frames", "fps", "weightless share", "interval IoU vs labels", "file"], rows)
    for e in errors:
        typer.echo(f"error: {e}", err=True)  # one line each, never wrapped to the terminal's width
    if errors:
        raise typer.Exit(1)
