"""Export a WM checkpoint as a self-contained TorchScript or ONNX model.

Both take raw joint-angle windows and explicit LSTM state and normalise inside::

    x  (B, T, D)  float32, rad; D = window_frames · K, frame-major (see wmtrain.windows)
    h0, c0 (layers, B, H) float32 (zeros to start)
    → w (B, T, K) in [0, 1],  h1, c1 (layers, B, H)

Stepping T = 1 at a time with the returned state is the stateful deployment mode. The metadata
(joint names, window layout, timestep rate, state sizes) is written next to the model as
``<model>.json`` and embedded: ONNX ``metadata_props`` key ``wmtrain``, TorchScript extra file
``wmtrain.json``.
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import torch

from wmlabel.dataset import atomic_write_bytes, atomic_write_text
from wmlabel.errors import InputError
from wmlabel.log import ONNX_TORCHVISION_NOTES, drop_log_records
from wmtrain.wm.checkpoint import WMBundle, load_bundle
from wmtrain.wm.model import WMExportable

FORMATS = {"torchscript": ".ts.pt", "onnx": ".onnx"}
#: the file-name endings an --out of each format may have (a notes.txt or a folder is never overwritten)
SUFFIXES = {"torchscript": (".pt", ".pth"), "onnx": (".onnx",)}


def export_metadata(bundle: WMBundle) -> dict:
    m = bundle.model
    return {
        "format": "wmtrain.wm.export/1",
        "robot": bundle.robot,
        "joint_names": bundle.joint_names,
        "timestep_hz": bundle.timestep_hz,
        "history_frames": bundle.config.history_frames,
        "future_frames": bundle.config.future_frames,
        "window_frames": bundle.config.window_frames,
        "input_dim": m.input_dim,
        "input_layout": "frame-major: x[f*K:(f+1)*K] = q (rad) of window frame f; f = 0..h-1 past (oldest first), "
        "h current, h+1.. future",
        "lstm_layers": m.lstm_layers,
        "lstm_hidden": m.lstm_hidden,
        "inputs": ["x (B,T,D)", "h0 (layers,B,H)", "c0 (layers,B,H)"],
        "outputs": ["w (B,T,K)", "h1", "c1"],
        "checkpoint": str(bundle.path) if bundle.path else None,
        "epoch": bundle.epoch,
    }


def _example(bundle: WMBundle, batch: int = 2, steps: int = 7):
    m = bundle.model
    x = torch.randn(batch, steps, m.input_dim) * 0.3
    h0, c0 = m.initial_state(batch, torch.device("cpu"))
    return x, h0, c0


def export_model(checkpoint: str | Path | WMBundle, fmt: str, out: str | Path | None = None) -> Path:
    """Write the model in ``fmt`` ("torchscript" or "onnx"); default path next to the checkpoint."""
    if fmt not in FORMATS:
        raise InputError(f"unknown export format '{fmt}' (known: {', '.join(FORMATS)})")
    if out is not None:
        from wmlabel.stages.output import check_out_path

        if Path(out).suffix.lower() not in SUFFIXES[fmt]:
            raise InputError(
                f"--out must name a {' or '.join(SUFFIXES[fmt])} file for --format {fmt} (e.g. best{FORMATS[fmt]})",
                out,
            )
        check_out_path(out, file=True)
    bundle = checkpoint if isinstance(checkpoint, WMBundle) else load_bundle(checkpoint, "cpu")
    bundle.model.to("cpu").eval()
    if out is None:
        base = bundle.path if bundle.path is not None else Path("wm")
        out = base.with_suffix(FORMATS[fmt])
    out = Path(out)
    if bundle.path is not None and out.resolve() == Path(bundle.path).resolve():
        raise InputError("export would overwrite the checkpoint itself; choose another --out", out)
    meta = export_metadata(bundle)
    wrapper = WMExportable(bundle.model).eval()
    example = _example(bundle)
    if fmt == "torchscript":
        with torch.no_grad(), warnings.catch_warnings():
            # nn.LSTM's input-size checks are Python branches; the sizes are fixed per model
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            traced = torch.jit.trace(wrapper, example, check_trace=False)
        buf = io.BytesIO()
        torch.jit.save(traced, buf, _extra_files={"wmtrain.json": json.dumps(meta)})
        atomic_write_bytes(out, buf.getvalue())
    else:
        import onnx

        buf = io.BytesIO()
        with torch.no_grad(), warnings.catch_warnings(), drop_log_records(*ONNX_TORCHVISION_NOTES):
            # the LSTM batch-size warning does not apply: h0/c0 are explicit inputs
            warnings.filterwarnings("ignore", message=".*batch_size other than 1.*")
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            torch.onnx.export(
                wrapper,
                example,
                buf,
                input_names=["x", "h0", "c0"],
                output_names=["w", "h1", "c1"],
                dynamic_axes={
                    "x": {0: "batch", 1: "time"},
                    "h0": {1: "batch"},
                    "c0": {1: "batch"},
                    "w": {0: "batch", 1: "time"},
                    "h1": {1: "batch"},
                    "c1": {1: "batch"},
                },
                opset_version=17,
                dynamo=False,
            )
        proto = onnx.load_from_string(buf.getvalue())
        entry = proto.metadata_props.add()
        entry.key, entry.value = "wmtrain", json.dumps(meta)
        atomic_write_bytes(out, proto.SerializeToString())
    atomic_write_text(out.with_suffix(out.suffix + ".json"), json.dumps(meta, indent=2) + "\n")
    return out
