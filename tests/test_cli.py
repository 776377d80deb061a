from __future__ import annotations

import importlib.util

from conftest import standing_motion
from typer.testing import CliRunner

from wmlabel import __version__
from wmlabel.cli import COMMANDS as LABEL_COMMANDS
from wmlabel.cli import app as label_app
from wmlabel.motion import save_robot_motion
from wmtrain.cli import COMMANDS as TRAIN_COMMANDS
from wmtrain.cli import app as train_app

runner = CliRunner()


def _present(commands):
    return [name for name, mod in commands if importlib.util.find_spec(mod) is not None]


def test_help_lists_every_command_with_one_line():
    for app, commands in ((label_app, LABEL_COMMANDS), (train_app, TRAIN_COMMANDS)):
        res = runner.invoke(app, ["--help"], terminal_width=200)
        assert res.exit_code == 0
        for name in _present(commands):
            line = next((ln for ln in res.output.splitlines() if ln.strip("│ ").startswith(name + " ")), None)
            assert line is not None, f"{name} missing from --help"
            assert len(line.strip("│ ")) > len(name) + 3, f"{name} has no help text"


def test_version():
    for app in (label_app, train_app):
        res = runner.invoke(app, ["--version"])
        assert res.exit_code == 0 and __version__ in res.output


def test_validate_reports_bad_files_in_one_line(g1, tmp_path):
    save_robot_motion(standing_motion(g1, 5), tmp_path / "good.parquet")
    (tmp_path / "bad.parquet").write_bytes(b"garbage")
    res = runner.invoke(label_app, ["validate", str(tmp_path)])
    assert res.exit_code == 1
    assert "ok  " in res.output and "good.parquet" in res.output
    bad_lines = [ln for ln in res.output.splitlines() if "bad.parquet" in ln]
    assert len(bad_lines) == 1 and "not a readable Parquet file" in bad_lines[0]


def test_unknown_robot_is_one_line_error():
    res = runner.invoke(label_app, ["robots", "no_such_robot"])
    assert res.exit_code == 1
    assert res.output.strip().count("\n") == 0 and "unknown robot profile 'no_such_robot'" in res.output


def test_robot_table():
    res = runner.invoke(label_app, ["robots", "g1_23dof"], terminal_width=200)
    assert res.exit_code == 0
    assert "left_elbow" in res.output and "left_shoulder_yaw" in res.output


def test_only_the_cli_layer_uses_the_cli_helpers():
    """``wmlabel.cliutil`` (typer, command registration) is the CLI layer's: the library below it (pipeline,
    stages, ...) prints its tables with ``wmlabel.tables`` and never imports it."""
    from test_architecture import import_graph

    graph = import_graph()
    assert "wmlabel.cliutil" in graph["wmlabel.commands.smooth"]  # the graph sees function-level imports
    cli_layer = ("wmlabel.cli", "wmlabel.cliutil", "wmlabel.commands", "wmtrain.cli", "wmtrain.commands")
    bad = sorted(
        m for m, deps in graph.items() if "wmlabel.cliutil" in deps and not m.startswith(cli_layer)
    )
    assert not bad, f"library modules import wmlabel.cliutil: {bad}"


def test_recorded_warnings_are_reissued_with_their_category():
    import warnings

    import pytest

    from wmlabel.cliutil import reissue_warnings
    from wmlabel.interop import InteropWarning
    from wmlabel.log import WeightlessWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.warn("a.pkl: joint names assumed", InteropWarning)
        warnings.warn("something else", UserWarning)
    with pytest.warns(WeightlessWarning) as shown:
        reissue_warnings(caught + caught)  # the same text twice is shown twice (one per file it came from)
    assert [(w.category, str(w.message)) for w in shown] == 2 * [
        (InteropWarning, "a.pkl: joint names assumed"),
        (WeightlessWarning, "something else"),
    ]


def test_export_warning_is_one_line_on_stderr(tmp_path):
    """29 → 23 joints drops the wrists: the command says so in one ``warning:`` line on stderr, stdout keeps the
    table only."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from wmlabel.robots import get_profile

    f = save_robot_motion(standing_motion(get_profile("g1_29dof"), 10, 50.0, "wrists"), tmp_path / "wrists.parquet")
    repo = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": repo + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = tmp_path / "out.npz"
    cmd = "from wmlabel.cli import app; app()"
    args = [sys.executable, "-c", cmd, "export", str(f), "--format", "mjlab-npz", "--robot", "g1_23dof", "--out"]
    res = subprocess.run([*args, str(out)], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning: clip 'wrists': joints not in g1_23dof dropped: ")
    assert "left_wrist_roll" in lines[0] and "dropped" not in res.stdout and out.is_file()
