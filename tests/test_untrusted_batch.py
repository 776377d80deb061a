"""Batches of untrusted files lose nothing silently: clip-id collisions and ``--out`` inside the inputs
are refused up front, one odd file is reported and skipped, an output folder that cannot be written
gives one line naming it, ``wmlabel run`` matching nothing fails, killing ``wmlabel run`` leaves no
worker behind, and ``--executor ray`` without Ray says how to install it."""

from __future__ import annotations

import errno
import os
import pickle
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import REPO, standing_motion
from typer.testing import CliRunner

import wmlabel.dataset as wds
from wmlabel.cli import app
from wmlabel.demo import write_demo_inputs
from wmlabel.errors import InputError
from wmlabel.motion import save_robot_motion

SHORT_SIT = {"task": "sit", "seat_height_m": 0.25, "duration_s": 4.0, "fps": 30.0}


def _cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _parquets(d: Path) -> list[str]:
    return sorted(p.name for p in d.glob("*.parquet")) if d.exists() else []


@pytest.fixture(scope="module")
def good_npz(tmp_path_factory) -> Path:
    """A short valid AMASS-layout recording (the demo's sit-down)."""
    ((path, _, _),) = write_demo_inputs([SHORT_SIT], tmp_path_factory.mktemp("good"))
    return path


def _copy(src: Path, dst: Path) -> Path:
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_bytes(src.read_bytes())
    return dst


def _motion_file(g1, path: Path, clip_id: str) -> Path:
    return save_robot_motion(standing_motion(g1, 60, 50.0, clip_id), path)


# ---------------------------------------------------------------------------- clip-id collisions


@pytest.mark.parametrize("command", ["retarget", "ingest"])
def test_sources_with_the_same_clip_id_are_refused_before_any_work(tmp_path, command):
    for a, b, clip in (("a/walk.npz", "b/walk.npz", "walk"), ("c/走る.npz", "c/座る.npz", "clip")):
        (tmp_path / a).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / b).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / a).write_bytes(b"x")
        (tmp_path / b).write_bytes(b"y")
        out = tmp_path / f"out_{clip}"
        res = _cli(command, tmp_path / a, tmp_path / b, "--out", out)
        assert res.exit_code == 1
        assert (
            f"error: two inputs would write the same clip '{clip}' ({tmp_path / a} and {tmp_path / b}); "
            "rename one or split the run" in res.output
        )
        assert not out.exists()


@pytest.mark.parametrize("command", ["smooth", "annotate"])
def test_motions_with_the_same_clip_id_are_refused(g1, tmp_path, command):
    a, b = (
        _motion_file(g1, tmp_path / "a" / "walk.parquet", "walk"),
        _motion_file(g1, tmp_path / "b" / "w.parquet", "walk"),
    )
    out = tmp_path / "out"
    res = _cli(command, a, b, "--out", out, *(["--scene", "flat"] if command == "annotate" else []))
    assert res.exit_code == 1
    assert f"two inputs would write the same clip 'walk' ({a} and {b})" in res.output
    assert _parquets(out) == []


def test_run_refuses_inputs_whose_path_derived_ids_still_collide(tmp_path, good_npz):
    # the same path below two input roots: the path-derived ids collide too
    a, b = _copy(good_npz, tmp_path / "r1" / "s" / "walk.npz"), _copy(good_npz, tmp_path / "r2" / "s" / "walk.npz")
    toml = tmp_path / "p.toml"
    toml.write_text(f'output = "{tmp_path / "out"}"\n[inputs]\npaths = ["{tmp_path / "r1"}", "{tmp_path / "r2"}"]\n')
    res = _cli("run", toml)
    assert res.exit_code == 1
    assert f"two inputs would write the same clip 's_walk' ({a} and {b})" in res.output
    assert not (tmp_path / "out" / "retarget").exists()


# ---------------------------------------------------------------------------- --out inside the inputs


@pytest.mark.parametrize("command", ["retarget", "ingest", "smooth", "annotate", "scene"])
def test_out_in_an_input_folder_is_refused_by_every_stage(g1, tmp_path, good_npz, command):
    src = tmp_path / "src"
    if command in ("retarget", "ingest"):
        _copy(good_npz, src / "walk.npz")
    else:
        _motion_file(g1, src / "walk.parquet", "walk")
    before = sorted(p.relative_to(src) for p in src.rglob("*"))
    for out, how in ((src, "is"), (src / "sub", "is inside")):
        args = ["scene", "infer", src, "--out", out] if command == "scene" else [command, src, "--out", out]
        res = _cli(*args, *(["--scene", "flat"] if command == "annotate" else []))
        assert res.exit_code == 1, res.output
        assert res.output.strip() == (
            f"error: {out}: --out {how} the input folder {src}: outputs would overwrite the "
            "input or be read back as input; choose another --out"
        )
    assert sorted(p.relative_to(src) for p in src.rglob("*")) == before


def test_out_equal_to_the_folder_of_an_input_file_is_refused(tmp_path, good_npz):
    f = _copy(good_npz, tmp_path / "walk.npz")
    res = _cli("retarget", f, "--out", tmp_path)
    assert res.exit_code == 1
    assert res.output.strip() == (
        f"error: {tmp_path}: --out is the folder of the input {f}: outputs would "
        "overwrite the input or mix with the inputs; choose another --out"
    )


# ---------------------------------------------------------------------------- odd files in a batch


def _odd_sources(d: Path) -> dict[str, Path]:
    """A .npy renamed .npz, a pickled dict named .npz, a GVHMR .pt whose fields have the wrong type."""
    import torch

    d.mkdir(parents=True, exist_ok=True)
    with open(d / "array.npy", "wb") as fh:
        np.save(fh, np.zeros((4, 3)))
    (d / "array.npy").rename(d / "renamed_npy.npz")
    (d / "pickled.npz").write_bytes(pickle.dumps({"poses": "not an array", "trans": 3}))
    torch.save(
        {"smpl_params_global": {"body_pose": "x", "global_orient": 1, "transl": [1.0], "betas": None}},
        d / "wrong_types.pt",
    )
    return {p.stem: p for p in d.iterdir()}


@pytest.mark.parametrize("command", ["ingest", "retarget"])
def test_odd_files_are_skipped_and_the_rest_processed(tmp_path, good_npz, monkeypatch, command):
    import wmlabel.ingest.amass as amass

    src = tmp_path / "src"
    odd = _odd_sources(src)
    _copy(good_npz, src / "good.npz")
    odd["unexpected"] = _copy(good_npz, src / "unexpected.npz")
    real = amass.read_amass

    def reader(path, **kw):  # a reader failing with an exception type nobody expects
        if Path(path).stem == "unexpected":
            raise ZeroDivisionError("division by zero")
        return real(path, **kw)

    monkeypatch.setattr(amass, "read_amass", reader)
    out = tmp_path / "out"
    res = _cli(command, src, "--out", out)
    assert res.exit_code == 1
    for path in odd.values():
        lines = [line for line in res.output.splitlines() if line.startswith(f"error: {path}: ")]
        assert len(lines) == 1 and lines[0].endswith(" (skipped)"), (path, res.output)
    assert re.search(
        r"error: .*unexpected\.npz: ZeroDivisionError: division by zero at test_untrusted_batch\.py:\d+ \(skipped\)",
        res.output,
    )
    assert _parquets(out) == ["good.parquet"]
    assert f"1 clip(s) written to {out}, 4 file(s) failed" in res.output


def test_unexpected_failure_in_smooth_is_skipped(g1, tmp_path, monkeypatch):
    import wmlabel.smooth as smooth_mod

    src = tmp_path / "src"
    for c in ("a", "b"):
        _motion_file(g1, src / f"{c}.parquet", c)
    real = smooth_mod.smooth
    monkeypatch.setattr(
        smooth_mod, "smooth", lambda m, *a: (_ for _ in ()).throw(KeyError("boom")) if m.clip_id == "a" else real(m, *a)
    )
    res = _cli("smooth", src, "--out", tmp_path / "out")
    assert res.exit_code == 1
    assert re.search(rf"error: {re.escape(str(src / 'a.parquet'))}: KeyError: 'boom' at .+ \(skipped\)", res.output)
    assert _parquets(tmp_path / "out") == ["b.parquet"]


def test_run_reports_odd_files_and_labels_the_rest(tmp_path, good_npz):
    src = tmp_path / "src"
    odd = _odd_sources(src)
    _copy(good_npz, src / "good.npz")
    toml = tmp_path / "p.toml"
    toml.write_text(f'output = "{tmp_path / "out"}"\n[inputs]\npaths = ["{src}"]\n[stages.retarget]\nfps = 30\n')
    res = _cli("run", toml, "--workers", 1)
    assert res.exit_code == 1
    assert _parquets(tmp_path / "out" / "labels") == ["good.parquet"]
    errors = (tmp_path / "out" / "_errors.jsonl").read_text()
    assert all(str(p) in errors for p in odd.values()) and "Traceback" not in res.output


def test_run_survives_a_failure_outside_the_stages(tmp_path, good_npz, monkeypatch):
    import wmlabel.pipeline.process as process

    src = tmp_path / "src"
    for c in ("a", "b"):
        _copy(good_npz, src / f"{c}.npz")
    real = process._clip_stages

    def flaky(task, profile, clip_id, out, res):
        if clip_id == "a":
            raise RuntimeError("bookkeeping broke")
        return real(task, profile, clip_id, out, res)

    monkeypatch.setattr(process, "_clip_stages", flaky)
    toml = tmp_path / "p.toml"
    toml.write_text(f'output = "{tmp_path / "out"}"\n[inputs]\npaths = ["{src}"]\n[stages.retarget]\nfps = 30\n')
    res = _cli("run", toml, "--workers", 1)
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert re.search(r"RuntimeError: bookkeeping broke at test_untrusted_batch\.py:\d+", res.output)
    assert _parquets(tmp_path / "out" / "labels") == ["b.parquet"]


# ---------------------------------------------------------------------------- output folder cannot be written


def _stage_args(command: str, src: Path, out: Path) -> list:
    if command == "scene":
        return ["scene", "infer", src, "--out", out]
    if command == "run":
        toml = src.parent / "p.toml"
        toml.write_text(f'output = "{out}"\n[inputs]\npaths = ["{src}"]\n')
        return ["run", toml, "--workers", 1]
    return [command, src, "--out", out, *(["--scene", "flat"] if command == "annotate" else [])]


@pytest.mark.parametrize("command", ["retarget", "ingest", "smooth", "annotate", "scene", "run"])
def test_read_only_output_is_one_line_naming_the_folder(g1, tmp_path, good_npz, monkeypatch, command):
    src = tmp_path / "src"
    if command in ("retarget", "ingest", "run"):
        _copy(good_npz, src / "walk.npz")
    else:
        _motion_file(g1, src / "walk.parquet", "walk")
    out = tmp_path / "out"

    def read_only(*args, dir=None, **kwargs):  # every file we write starts as a temp file in its folder
        raise OSError(errno.EROFS, "Read-only file system", str(dir))

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    res = _cli(*_stage_args(command, src, out))
    assert res.exit_code == 1
    assert res.output.strip().splitlines() == [f"error: {out}: cannot write (Read-only file system)"]


def test_out_that_is_a_file_is_one_line(g1, tmp_path):
    _motion_file(g1, tmp_path / "src" / "a.parquet", "a")
    (tmp_path / "out").write_text("a file, not a folder")
    res = _cli("smooth", tmp_path / "src", "--out", tmp_path / "out")
    assert res.exit_code == 1
    assert res.output.strip() == f"error: {tmp_path / 'out'}: cannot write (a file is in the way: not a folder)"


def _disk_full(monkeypatch) -> None:
    """Every Parquet, report and record write fails with ENOSPC (the folder probe still succeeds)."""
    import wmlabel.pipeline.runner as runner

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pq, "write_table", full)
    monkeypatch.setattr(wds, "atomic_write_bytes", full)
    monkeypatch.setattr(runner, "append_line", full)


@pytest.mark.parametrize("command", ["smooth", "annotate"])
def test_full_disk_is_one_line_naming_the_folder(g1, tmp_path, monkeypatch, command):
    src = tmp_path / "src"
    for c in ("a", "b"):
        _motion_file(g1, src / f"{c}.parquet", c)
    out = tmp_path / "out"
    _disk_full(monkeypatch)
    res = _cli(*_stage_args(command, src, out))
    assert res.exit_code == 1
    assert res.output.strip().splitlines() == [f"error: {out}: cannot write (No space left on device)"]


def test_run_on_a_full_disk_prints_its_summary_and_exits_1(tmp_path, good_npz, monkeypatch):
    src = tmp_path / "src"
    for c in ("a", "b"):
        _copy(good_npz, src / f"{c}.npz")
    out = tmp_path / "out"
    toml = tmp_path / "p.toml"
    toml.write_text(f'output = "{out}"\n[inputs]\npaths = ["{src}"]\n[stages.retarget]\nfps = 30\n')
    _disk_full(monkeypatch)
    res = _cli("run", toml, "--workers", 1)
    assert res.exit_code == 1
    assert "Traceback" not in res.output and "stages" in res.output and "failed" in res.output
    assert "1 input(s) not run: the run stopped at an output that cannot be written" in res.output
    assert re.search(
        rf"^error: {re.escape(str(out))}(/retarget)?: cannot write \(No space left on device\)$", res.output, re.M
    )


# ---------------------------------------------------------------------------- run: no inputs, ray


def test_run_whose_inputs_match_nothing_fails(tmp_path):
    toml = tmp_path / "p.toml"
    toml.write_text(f'output = "{tmp_path / "out"}"\n[inputs]\npaths = ["{tmp_path}/nothing/**/*.npz"]\n')
    res = _cli("run", toml)
    assert res.exit_code == 1
    assert res.output.strip() == (
        f"error: {toml}: the inputs match no motion file (paths: {tmp_path}/nothing/**/*.npz; "
        "excluded: none; files under the output root are never inputs)"
    )


def test_executor_ray_without_ray_says_how_to_install_it(tmp_path, good_npz, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    toml = tmp_path / "p.toml"
    toml.write_text(f'output = "{tmp_path / "out"}"\n[inputs]\npaths = ["{good_npz}"]\n')
    res = _cli("run", toml, "--executor", "ray")
    assert res.exit_code == 1
    assert res.output.strip() == "error: --executor ray needs the 'ray' package: pip install 'weightless[cluster]'"
    assert not (tmp_path / "out" / "retarget").exists()
    from wmlabel.pipeline.executors import get_executor

    with pytest.raises(InputError, match=r"weightless\[cluster\]"):
        get_executor("ray")


# ---------------------------------------------------------------------------- killing wmlabel run


def _workers_of(pid: int) -> list[int]:
    """Live pool workers (spawned interpreters) whose parent is ``pid``."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and b"spawn_main" in cmd:
            found.append(int(d.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc (Linux)")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killing_run_leaves_no_live_workers(tmp_path, sig):
    src = tmp_path / "src"
    write_demo_inputs([{"task": "sit", "seat_height_m": h} for h in (0.2, 0.25, 0.3)], src)
    toml = tmp_path / "p.toml"
    toml.write_text(f'output = "{tmp_path / "out"}"\n[inputs]\npaths = ["{src}"]\n')
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    log = open(tmp_path / "run.log", "wb")  # a file, not a pipe: a surviving worker must not block the wait
    proc = subprocess.Popen(
        [sys.executable, "-m", "wmlabel.cli", "run", str(toml), "--workers", "2"],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        deadline, workers = time.monotonic() + 120, []
        while time.monotonic() < deadline and len(workers) < 2 and proc.poll() is None:
            time.sleep(0.2)
            workers = _workers_of(proc.pid)
        assert len(workers) == 2, "the pool did not start"
        proc.send_signal(sig)
        proc.wait(timeout=60)
        if sig == signal.SIGTERM:  # handled like Ctrl-C
            out = (tmp_path / "run.log").read_bytes()
            assert proc.returncode == 130 and b"interrupted" in out, out
        time.sleep(5)
        assert [w for w in workers if _alive(w)] == []
    finally:
        log.close()
        if proc.poll() is None:
            proc.kill()
