"""Checks on the shape of the code base as a whole: lint, import direction, module and function size, no process tags.

The import graph is built from the source (``ast``), not by importing: every ``import`` / ``from ... import``
statement counts, inside functions too, with relative imports resolved. An edge goes to the deepest project module
a statement names (``from wmlabel.scene import model`` → ``wmlabel.scene.model``; ``from wmlabel.scene.infer import
infer_scene`` → the package ``wmlabel.scene.infer``); the implicit import of parent packages is not an edge.
"""

from __future__ import annotations

import ast
import graphlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("wmlabel", "wmtrain")

#: the most lines a module and a function may have without a written reason
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 80
#: a module's or function's docstring carries a line starting with this to exceed the limits above
LONG_MARKER = "Long because:"

#: the command-line entry modules that register the commands (they are the CLI layer themselves)
CLI_MODULES = {"wmlabel.cli", "wmtrain.cli"}


def _source_files(roots=PACKAGES) -> list[Path]:
    return sorted(p for r in roots for p in (REPO / r).rglob("*.py") if "__pycache__" not in p.parts)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in _source_files()}


def _resolve(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The absolute module a ``from`` statement imports from (relative levels resolved)."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _deepest(name: str, modules: dict[str, Path]) -> str | None:
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        cand = ".".join(parts[:k])
        if cand in modules:
            return cand
    return None


def import_graph() -> dict[str, set[str]]:
    """Project module → the project modules it imports (anywhere in its source)."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(node, mod, is_pkg)
                targets = [f"{base}.{a.name}" if base else a.name for a in node.names]
            for t in targets:
                dep = _deepest(t, modules)
                if dep is not None and dep != mod:
                    graph[mod].add(dep)
    return graph


def _is_command_module(name: str) -> bool:
    return ".commands." in f".{name}." and name.split(".")[0] in PACKAGES


def test_import_graph_sees_relative_and_function_level_imports():
    graph = import_graph()
    assert "wmlabel.geometry" in graph["wmlabel.annotate.support"]
    assert "wmlabel.scene.infer.config" in graph["wmlabel.scene.infer.scene"]
    assert "wmlabel.scene.presets" in graph["wmlabel.testing.scripted"]  # imported inside functions


def test_project_imports_are_acyclic():
    graph = import_graph()
    try:
        list(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as exc:
        cycle = exc.args[1]
        pytest.fail("import cycle: " + " -> ".join(cycle))


def test_scene_and_annotate_do_not_depend_on_each_other():
    graph = import_graph()
    for a, b in (("wmlabel.scene", "wmlabel.annotate"), ("wmlabel.annotate", "wmlabel.scene.infer")):
        bad = sorted((m, d) for m, deps in graph.items() if m.startswith(a) for d in deps if d.startswith(b))
        assert not bad, f"{a} imports {b}: {bad}"


def test_only_the_cli_layer_imports_commands():
    graph = import_graph()
    bad = sorted(
        f"{m} imports {d}"
        for m, deps in graph.items()
        if not _is_command_module(m) and m not in CLI_MODULES and not m.endswith(".commands")
        for d in deps
        if _is_command_module(d)
    )
    assert not bad, "library modules import the CLI layer:\n  " + "\n  ".join(bad)


def _has_reason(node) -> bool:
    doc = ast.get_docstring(node) or ""
    return any(line.strip().startswith(LONG_MARKER) for line in doc.splitlines())


def size_offenders(paths: list[Path]) -> list[str]:
    """Modules over MAX_MODULE_LINES and functions over MAX_FUNCTION_LINES (decorators and docstring included)
    without a ``Long because:`` line in their docstring."""
    out = []
    for path in paths:
        text = path.read_text(encoding="utf-8")
        tree = ast.parse(text, filename=str(path))
        rel = path.relative_to(REPO)
        n = len(text.splitlines())
        if n > MAX_MODULE_LINES and not _has_reason(tree):
            out.append(f"{rel}: {n} lines")
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                length = node.end_lineno - first + 1
                if length > MAX_FUNCTION_LINES and not _has_reason(node):
                    out.append(f"{rel}:{node.lineno} {node.name}(): {length} lines")
    return out


def test_size_check_finds_a_long_function_and_honours_the_reason(tmp_path, monkeypatch):
    monkeypatch.setattr(sys.modules[__name__], "REPO", tmp_path)
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    (tmp_path / "long.py").write_text(f"def f():\n{body}\n")
    (tmp_path / "ok.py").write_text(f'def f():\n    """{LONG_MARKER} one table of constants."""\n{body}\n')
    assert size_offenders([tmp_path / "long.py", tmp_path / "ok.py"]) == [
        f"long.py:1 f(): {MAX_FUNCTION_LINES + 1} lines"
    ]


def test_modules_and_functions_are_small():
    offenders = size_offenders(_source_files())
    assert not offenders, (
        f"over {MAX_MODULE_LINES} lines per module / {MAX_FUNCTION_LINES} per function without a "
        f"'{LONG_MARKER}' line in the docstring:\n  " + "\n  ".join(offenders)
    )


#: process tags: bracketed work-item labels ("[<name> hook]", "[<name> backend]") and issue numbers
TAG_PATTERNS = (
    re.compile(r"\[[\w -]+ (?:hook|backend)\b[^\]]*\]", re.IGNORECASE),
    re.compile(r"\bissues? #?\d+", re.IGNORECASE),
)


def _text_files() -> list[Path]:
    roots = [REPO / "wmlabel", REPO / "wmtrain", REPO / "tests", REPO / "bench", REPO / "docs", REPO / "pipelines"]
    files = [p for r in roots if r.is_dir() for p in r.rglob("*") if p.suffix in (".py", ".md", ".toml")]
    files += [p for p in REPO.glob("*") if p.suffix in (".md", ".toml")]
    return sorted(p for p in files if "__pycache__" not in p.parts)


def tag_lines(paths: list[Path]) -> list[str]:
    out = []
    for path in paths:
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if any(p.search(line) for p in TAG_PATTERNS):
                out.append(f"{path.relative_to(REPO)}:{i}: {line.strip()[:100]}")
    return out


def test_tag_patterns_catch_work_item_tags_only():
    tagged = ["x = 1  # [" + "warp backend]", "see (" + "issue 13)", "[scene-infer " + "hook, commands/x.py] y"]
    clean = ["a [0, 1] range", "no issues here", "the backend (cpu or warp)"]
    assert all(any(p.search(s) for p in TAG_PATTERNS) for s in tagged)
    assert not any(p.search(s) for s in clean for p in TAG_PATTERNS)


def test_no_process_tags_in_code_or_docs():
    found = tag_lines([p for p in _text_files() if p != Path(__file__).resolve()])
    assert not found, "comments and docs explain the code, not the history of the work:\n  " + "\n  ".join(found)


def test_ruff_clean():
    """``ruff check`` (settings: ruff.toml) passes on the whole tree."""
    ruff = pytest.importorskip("ruff", reason="ruff is not installed (pip install -e '.[test]')")
    exe = ruff.find_ruff_bin()
    res = subprocess.run(
        [exe, "check", "--no-cache", "--output-format", "concise", "."], cwd=REPO, capture_output=True, text=True
    )
    assert res.returncode == 0, res.stdout[-6000:] + res.stderr[-2000:]
