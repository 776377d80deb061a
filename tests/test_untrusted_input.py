"""Files from strangers: no reader runs code from a file, and odd files and bad specs get one line
``error: FILE: problem`` and a non-zero exit, through the command line.

Every payload test first proves that its payload is real (loading the file the unsafe way creates
the marker file), then that our reader refuses the file and the marker does not appear.
"""

from __future__ import annotations

import io
import pickle

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from wmlabel.cli import app
from wmlabel.errors import InputError
from wmlabel.log import WeightlessWarning
from wmlabel.safe_load import load_pickle


class Payload:
    """Unpickling this calls ``open(marker, "w")``, which creates the marker file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _cli(*args):
    res = CliRunner().invoke(app, [str(a) for a in args])
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    return res


def _assert_one_line_error(res, path, needle):
    """Exit code 1 and ``error: <path>: ...needle...`` on one line, no traceback."""
    assert res.exit_code == 1, res.output
    assert "Traceback" not in res.output
    lines = [ln for ln in res.output.splitlines() if ln.startswith("error: ")]
    assert lines, res.output
    assert lines[0].startswith(f"error: {path}: "), lines[0]
    assert needle in lines[0], lines[0]


def _amass(path, T=8, **over):
    fields = {
        "poses": np.zeros((T, 156)),
        "trans": np.tile([0.0, 0.0, 0.9], (T, 1)),
        "betas": np.zeros(16),
        "gender": np.array("female"),
        "mocap_framerate": np.array(60.0),
    }
    fields.update(over)
    np.savez(path, **fields)
    return path


def _control(load, marker):
    """The unsafe load runs the payload: the marker appears (so the refusal below means something)."""
    try:
        load()
    except Exception:  # the payload's return value is not a valid motion; only the marker matters
        pass
    assert marker.exists(), "control: the payload did not run when loaded unsafely"


# ---------------------------------------------------------------------------- payloads never run


def test_pickle_renamed_npz_does_not_run(tmp_path):
    src, marker = tmp_path / "walk.npz", tmp_path / "marker"
    src.write_bytes(pickle.dumps({"poses": Payload(marker)}))
    _control(lambda: np.load(src, allow_pickle=True), marker)
    marker.unlink()
    res = _cli("ingest", src, "--out", tmp_path / "out")
    _assert_one_line_error(res, src, "is a pickle, not an .npz archive")
    assert not marker.exists()
    res = _cli("import", src, "--format", "mjlab-npz", "--out", tmp_path / "out2")
    _assert_one_line_error(res, src, "is a pickle, not an .npz archive")
    assert not marker.exists() and not (tmp_path / "out2").exists()


def test_object_array_inside_real_npz_does_not_run(tmp_path):
    marker = tmp_path / "marker"
    src = _amass(tmp_path / "walk.npz", poses=np.array([Payload(marker)], dtype=object))
    _control(lambda: np.load(src, allow_pickle=True)["poses"], marker)
    marker.unlink()
    res = _cli("ingest", src, "--out", tmp_path / "out")
    _assert_one_line_error(res, src, "field 'poses' holds Python objects (a pickle)")
    assert not marker.exists()
    peer = tmp_path / "peer.npz"
    np.savez(
        peer, fps=np.array([50.0]), joint_pos=np.zeros((4, 29)), joint_names=np.array([Payload(marker)], dtype=object)
    )
    res = _cli("import", peer, "--format", "holosoma-npz", "--out", tmp_path / "out2")
    _assert_one_line_error(res, peer, "field 'joint_names' holds Python objects")
    assert not marker.exists()


def test_amass_object_gender_and_unused_object_field_are_not_unpickled(tmp_path):
    marker = tmp_path / "marker"
    src = _amass(
        tmp_path / "walk.npz",
        gender=np.array(Payload(marker), dtype=object),
        markers_latent_vids=np.array([Payload(marker)], dtype=object),
    )
    with pytest.warns(WeightlessWarning) as rec:  # shown on stderr as "warning: ..." outside pytest
        res = _cli("ingest", src, "--out", tmp_path / "out")
    assert res.exit_code == 0, res.output
    assert not marker.exists()
    shown = "\n".join(str(w.message) for w in rec)
    assert "'gender' is stored as a Python object" in shown and "['markers_latent_vids']" in shown
    from wmlabel.motion import load_human_motion

    hm = load_human_motion(tmp_path / "out" / "walk.parquet")
    assert hm.metadata["ingest"]["gender"] == "neutral" and hm.num_frames == 8


def test_crafted_pt_does_not_run(tmp_path):
    src, marker = tmp_path / "hmr4d_results.pt", tmp_path / "marker"
    torch.save({"smpl_params_global": {"body_pose": Payload(marker)}}, src)
    _control(lambda: torch.load(src, weights_only=False), marker)
    marker.unlink()
    res = _cli("ingest", src, "--out", tmp_path / "out")
    _assert_one_line_error(res, src, "holds a Python object of type")
    assert "refused unrun" in res.output and not marker.exists()


def test_crafted_pkl_does_not_run(tmp_path):
    src, marker = tmp_path / "gmr.pkl", tmp_path / "marker"
    src.write_bytes(pickle.dumps({"fps": 30, "root_pos": Payload(marker)}))
    _control(lambda: pickle.loads(src.read_bytes()), marker)
    marker.unlink()
    res = _cli("import", src, "--format", "gmr-pkl", "--out", tmp_path / "out")
    _assert_one_line_error(res, src, "refusing to load io.open")
    assert not marker.exists() and not (tmp_path / "out").exists()


def test_crafted_body_model_does_not_run(tmp_path):
    models, marker = tmp_path / "models", tmp_path / "marker"
    models.mkdir()
    (models / "SMPL_NEUTRAL.pkl").write_bytes(pickle.dumps({"v_template": Payload(marker)}, protocol=2))
    _control(
        lambda: pickle.loads((models / "SMPL_NEUTRAL.pkl").read_bytes(), encoding="latin1"), marker
    )  # smplx's load
    marker.unlink()
    src = _amass(tmp_path / "walk.npz", poses=np.zeros((8, 72)))
    res = _cli("ingest", src, "--out", tmp_path / "out", "--body-model-dir", models)
    _assert_one_line_error(res, models / "SMPL_NEUTRAL.pkl", "refusing to load io.open")
    assert not marker.exists()
    # a model that still holds chumpy objects: refused with the way out
    (models / "SMPL_NEUTRAL.pkl").write_bytes(b"\x80\x02cchumpy.ch\nCh\nq\x00)\x81q\x01.")
    res = _cli("ingest", src, "--out", tmp_path / "out", "--body-model-dir", models)
    _assert_one_line_error(res, models / "SMPL_NEUTRAL.pkl", "chumpy.ch.Ch")
    assert "tools/clean_ch.py" in res.output


class _GadgetPickler(pickle.Pickler):
    """Writes what numpy's own pickles name, with crafted arguments or state."""

    def __init__(self, fh, reduce):
        super().__init__(fh, protocol=2)
        self._reduce = reduce

    def reducer_override(self, obj):
        return self._reduce(obj) if isinstance(obj, _Marked) else NotImplemented


class _Marked:
    pass


def _gadget(tmp_path, reduce) -> object:
    buf = io.BytesIO()
    _GadgetPickler(buf, reduce).dump({"x": _Marked()})
    path = tmp_path / "gadget.pkl"
    path.write_bytes(buf.getvalue())
    with pytest.raises(InputError) as exc:
        load_pickle(path)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)
    return str(exc.value)


def test_restricted_unpickler_limits_numpy_paths_to_plain_dtypes(tmp_path):
    from numpy._core.multiarray import _reconstruct

    marker = tmp_path / "marker"
    obj_dtype = np.dtype("O")
    # an object array rebuilt by numpy's own _reconstruct, its items a payload
    msg = _gadget(
        tmp_path, lambda o: (_reconstruct, (np.ndarray, (0,), b"b"), (1, (1,), obj_dtype, False, [Payload(marker)]))
    )
    assert "refusing dtype object" in msg
    # a plain dtype whose pickled state claims object fields / flags
    msg = _gadget(
        tmp_path,
        lambda o: (np.dtype, ("f8", False, True), (3, "<", None, ("a",), {"a": (np.dtype("f8"), 0)}, 8, 1, 63)),
    )
    assert "crafted state for dtype" in msg
    # a record dtype, and a base ndarray called with an object dtype
    assert "refusing dtype" in _gadget(tmp_path, lambda o: (np.dtype, ([("a", "f8"), ("b", "O")],)))
    assert "refusing dtype object" in _gadget(tmp_path, lambda o: (np.ndarray, ((2,), "O")))
    # setting the state of something that is not an array or dtype
    assert "refusing to set the state" in _gadget(tmp_path, lambda o: (bytearray, (b"ab",), {"__class__": 1}))
    assert not marker.exists()


def test_restricted_unpickler_still_reads_numpy_pickles(tmp_path):
    data = {
        "a": np.arange(6.0).reshape(2, 3),
        "b": np.array(["x", "yy"]),
        "c": np.float64(3.5),
        "d": [1, "s", None, (2.0,)],
        "e": np.array([True, False]),
        "f": np.arange(3, dtype=">i4"),
        "g": np.asfortranarray(np.ones((2, 3), np.float32)),
        "h": b"raw",
    }
    for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
        path = tmp_path / f"p{protocol}.pkl"
        path.write_bytes(pickle.dumps(data, protocol=protocol))
        back, ref = load_pickle(path), pickle.loads(path.read_bytes())
        for k, v in ref.items():
            assert type(back[k]) is type(v)
            if isinstance(v, np.ndarray):
                assert (
                    back[k].dtype == v.dtype
                    and np.array_equal(back[k], v)
                    and back[k].flags.f_contiguous == v.flags.f_contiguous
                )
            else:
                assert back[k] == v


# ---------------------------------------------------------------------------- odd files


def _zip_npy(path):
    np.save(path.with_suffix(".npy"), np.zeros((4, 3)))
    path.with_suffix(".npy").rename(path)
    return path


@pytest.mark.parametrize(
    "make, needle",
    [
        (_zip_npy, "is a single .npy array, not an .npz archive of named fields"),
        (lambda p: p.write_bytes(pickle.dumps({"poses": np.zeros((3, 156))})), "is a pickle, not an .npz archive"),
        (lambda p: p.write_bytes(b""), "is empty (0 bytes)"),
        (lambda p: p.write_text("hello"), "is not an .npz archive (not a zip file)"),
        (lambda p: _amass(p, T=0), "has 0 frames"),
        (
            lambda p: np.savez(p, poses=np.zeros((3, 156)), mocap_framerate=30.0),
            "AMASS file without 'trans' (keys: mocap_framerate, poses)",
        ),
        (lambda p: _amass(p, trans=np.array(["a", "b"])), "field 'trans' holds <U1 values, expected numbers"),
        (lambda p: _amass(p, mocap_framerate=np.array("fast")), "field 'mocap_framerate' holds <U4 values"),
        (lambda p: _amass(p, poses=np.zeros((8, 10))), "'poses' has shape (8, 10), expected (N, 72 | 156 | 165)"),
    ],
)
def test_odd_npz_files_get_one_line(tmp_path, make, needle):
    src = tmp_path / "clip.npz"
    make(src)
    _assert_one_line_error(_cli("ingest", src, "--out", tmp_path / "out"), src, needle)


def test_truncated_npz_gets_one_line(tmp_path):
    src = _amass(tmp_path / "clip.npz")
    src.write_bytes(src.read_bytes()[:300])
    _assert_one_line_error(
        _cli("ingest", src, "--out", tmp_path / "out"), src, "is not a readable .npz archive (BadZipFile"
    )


@pytest.mark.parametrize(
    "params, needle",
    [
        (
            {
                "smpl_params_global": {
                    "global_orient": "x",
                    "body_pose": torch.zeros(5, 63),
                    "transl": torch.zeros(5, 3),
                }
            },
            "global_orient' holds <U1 values",
        ),
        (
            {
                "smpl_params_global": {
                    "global_orient": torch.zeros(5, 3),
                    "body_pose": torch.zeros(5, 10),
                    "transl": torch.zeros(5, 3),
                }
            },
            "body_pose' has shape (5, 10), expected (N, 63)",
        ),
        (
            {
                "smpl_params_global": {
                    "global_orient": torch.zeros(5, 3),
                    "body_pose": torch.zeros(5, 63),
                    "transl": torch.zeros(4, 3),
                }
            },
            "disagree on the frame count",
        ),
        (
            {"smpl_params_global": {"global_orient": torch.zeros(5, 3)}},
            "'smpl_params_global' lacks ['body_pose', 'transl']",
        ),
        ({"smpl_params_global": torch.zeros(3)}, "'smpl_params_global' is a Tensor, expected a dict of tensors"),
        (
            {
                "smpl_params_global": {
                    "global_orient": torch.zeros(0, 3),
                    "body_pose": torch.zeros(0, 63),
                    "transl": torch.zeros(0, 3),
                }
            },
            "has 0 frames",
        ),
        ([1, 2, 3], "not a GVHMR result"),
    ],
)
def test_gvhmr_fields_of_wrong_type_or_shape_get_one_line(tmp_path, params, needle):
    src = tmp_path / "hmr4d_results.pt"
    torch.save(params, src)
    _assert_one_line_error(_cli("ingest", src, "--out", tmp_path / "out"), src, needle)


def _npy_named_pt(path):
    np.save(path.with_suffix(".npy"), np.zeros(3))
    path.with_suffix(".npy").rename(path)


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda p: p.write_bytes(pickle.dumps({"smpl_params_global": {}})), "is a plain pickle, not a torch.save file"),
        (_npy_named_pt, "is a single .npy array, not a torch.save file"),
        (lambda p: p.write_bytes(b""), "is empty (0 bytes)"),
        (lambda p: p.write_text("hello"), "is not a torch.save file (neither a zip archive nor the legacy format)"),
        (
            lambda p: torch.save({"smpl_params_global": {"transl": np.zeros((3, 3))}}, p),
            "holds a Python object of type",
        ),
    ],
)
def test_odd_pt_files_get_one_line(tmp_path, make, needle):
    src = tmp_path / "hmr4d_results.pt"
    make(src)
    _assert_one_line_error(_cli("ingest", src, "--out", tmp_path / "out"), src, needle)


def test_peer_npz_with_zero_frames_or_missing_keys(tmp_path):
    z = tmp_path / "zero.npz"
    np.savez(z, fps=np.array([50.0]), joint_pos=np.zeros((0, 36)), joint_vel=np.zeros((0, 35)))
    _assert_one_line_error(
        _cli("import", z, "--format", "mjlab-npz", "--robot", "g1_29dof", "--out", tmp_path / "o"), z, "has 0 frames"
    )
    m = tmp_path / "nojoints.npz"
    np.savez(m, fps=np.array([50.0]), body_pos_w=np.zeros((3, 30, 3)))
    _assert_one_line_error(
        _cli("import", m, "--format", "mjlab-npz", "--out", tmp_path / "o"), m, "lacks the field 'joint_pos'"
    )
    b = tmp_path / "nobodies.npz"
    np.savez(b, fps=np.array([50.0]), joint_pos=np.zeros((3, 23)))
    _assert_one_line_error(
        _cli("import", b, "--format", "mjlab-npz", "--out", tmp_path / "o"),
        b,
        "lacks the field(s) ['body_pos_w', 'body_quat_w']",
    )


# ---------------------------------------------------------------------------- scene specs and files


@pytest.mark.parametrize(
    "spec, needle",
    [
        ("chair:seat_height_m=abc", "error: scene preset 'chair': seat_height_m must be a number, got 'abc'"),
        (
            "chair:height=0.3",
            "error: scene preset 'chair' has no parameter(s) height (its parameters, with defaults: "
            "seat_height_m=0.25, seat_depth_m=0.4, seat_width_m=0.45, front_x_m=-0.05)",
        ),
        ("bed:incline_deg=inf", "error: scene preset 'bed': incline_deg must be a finite number, got inf"),
        ("wall:side=3", "error: scene preset 'wall': side must be text, got 3.0"),
        (
            "sofa",
            "error: scene spec 'sofa' is neither a preset (flat, chair, bed, wall) nor an existing scene or mesh file",
        ),
    ],
)
def test_bad_scene_specs_through_the_cli(spec, needle):
    res = _cli("scene", "show", spec)
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert res.output.strip().splitlines() == [needle]


@pytest.mark.parametrize(
    "text, needle",
    [
        (
            '[[boxes]]\nname = "seat"\ncenter_m = [0, 0, 0.1]\nhalf_size_m = "big"\n',
            "box 'seat': half_size_m must be a list of 3 numbers, got 'big'",
        ),
        (
            '[[boxes]]\nname = "seat"\ncenter_m = [0, 0, 0.1]\nhalf_size_m = [0.2, "a", 0.1]\n',
            "box 'seat': half_size_m must be a list of 3 numbers",
        ),
        (
            '[[boxes]]\nname = "seat"\ncenter_m = [0, 0]\nhalf_size_m = [0.2, 0.2, 0.1]\n',
            "box 'seat': center_m must be a list of 3 numbers, got [0, 0]",
        ),
        (
            '[[boxes]]\nname = "seat"\ncenter = [0, 0, 0]\nhalf_size_m = [0.2, 0.2, 0.1]\n',
            "box 'seat': unknown field(s) ['center'] (valid: name, kind, center_m",
        ),
        ('friction = "high"\n', "'friction' must be a number, got 'high'"),
        ('colour = "red"\n', "unknown scene field(s) ['colour'] (valid: name, frame, ground, friction, source, boxes)"),
    ],
)
def test_bad_scene_files_through_the_cli(tmp_path, text, needle):
    p = tmp_path / "scene.toml"
    p.write_text(text)
    res = _cli("scene", "show", p)
    assert res.exit_code == 1 and "Traceback" not in res.output
    line = res.output.strip()
    assert "\n" not in line and line.startswith(f"error: {p}: ") and needle in line, line
