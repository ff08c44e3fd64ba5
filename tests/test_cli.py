"""One command line: ``crossdex --help`` lists every subcommand, each ``crossdex <sub> --help`` works, the console
script and ``python -m crossdex.cli`` are the same command, and no library module outside ``crossdex.cli`` parses
command lines (imports argparse)."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

from crossdex.cli import COMMANDS, main, parse

SRC = Path(__file__).resolve().parents[1] / "src" / "crossdex"
CLI_DIR = SRC / "cli"
HELPERS = {"__init__", "__main__", "common", "grasps", "rollouts"}  # cli modules that are no subcommand


def listed_commands(help_text: str) -> dict[str, str]:
    """``{subcommand: description}`` of ``crossdex --help`` (a description may wrap onto the next lines)."""
    block = help_text.split("COMMAND\n", 2)[-1].split("\noptions:")[0]
    found: dict[str, str] = {}
    name = None
    for line in block.splitlines():
        if m := re.match(r"^    (\S+)(?:\s+(.*))?$", line):
            name = m[1]
            found[name] = (m[2] or "").strip()
        elif name and line.strip():
            found[name] = f"{found[name]} {line.strip()}".strip()
    return found


def test_help_lists_every_subcommand_with_its_description():
    crossdex = Path(sys.executable).parent / "crossdex"
    run = subprocess.run([str(crossdex), "--help"], capture_output=True, text=True, timeout=60,
                         env={"COLUMNS": "200", "PATH": ""})
    assert run.returncode == 0, run.stderr
    listed = listed_commands(run.stdout)
    assert listed == {name: help for name, (_, help) in COMMANDS.items()}
    assert all(listed.values())  # a one-line description each
    same = subprocess.run([sys.executable, "-m", "crossdex.cli", "--help"], capture_output=True, text=True,
                          timeout=60, env={"COLUMNS": "200", "PATH": ""})
    assert same.returncode == 0 and same.stdout == run.stdout


def test_every_subcommand_module_is_registered():
    modules = {p.stem for p in CLI_DIR.glob("*.py")} - HELPERS
    assert modules == {module for module, _ in COMMANDS.values()}


@pytest.mark.parametrize("name", list(COMMANDS))
def test_each_subcommand_help_exits_zero(name, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([name, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: crossdex {name} ") and "--help" in out


def test_bad_usage_names_the_subcommand(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["tables", "--bogus"])
    assert exit_.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == "crossdex tables: error: unrecognized arguments: --bogus"
    with pytest.raises(SystemExit) as exit_:
        main(["nope"])
    assert exit_.value.code == 2


def test_options_abbreviate_as_before_but_not_where_options_are_passed_on():
    assert parse(["tables", "--pub"])[0].publish  # argparse's abbreviations, as the commands took them
    args, _ = parse(["teachers", "--objects", "box", "--object", "025_mug"])
    assert args.objects == "box" and args.passed_on == ["--object", "025_mug"]  # a teacher's option, not --objects


def argparse_importers(root: Path, allowed: Path) -> list[str]:
    """The modules under ``root`` outside ``allowed`` that import argparse."""
    found = []
    for path in sorted(root.rglob("*.py")):
        if path.is_relative_to(allowed):
            continue
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n == "argparse" or n.startswith("argparse.") for n in names):
                found.append(str(path.relative_to(root)))
                break
    return found


def test_library_modules_import_no_argparse(tmp_path):
    assert argparse_importers(SRC, CLI_DIR) == []
    # the check itself finds one
    (tmp_path / "pkg" / "cli").mkdir(parents=True)
    (tmp_path / "pkg" / "cli" / "ok.py").write_text("import argparse\n")
    (tmp_path / "pkg" / "lib.py").write_text("def f():\n    from argparse import Namespace\n")
    assert argparse_importers(tmp_path / "pkg", tmp_path / "pkg" / "cli") == ["lib.py"]


def test_the_makefile_and_the_offline_scripts_run_existing_subcommands():
    """The Makefile and tools/offline start the project's commands as ``crossdex SUB`` or ``python -m crossdex.cli
    SUB`` with a subcommand that exists (a library module run with ``-m`` would do nothing), and only tools/ scripts
    that exist."""
    root = SRC.parents[1]
    for path in [root / "Makefile", *sorted((root / "tools" / "offline").glob("*.sh"))]:
        text = path.read_text()
        for module, sub in re.findall(r"-m (crossdex[\w.]*) ?([\w-]*)", text):
            assert module == "crossdex.cli" and sub in COMMANDS, (path.name, module, sub)
        for sub in re.findall(r"/crossdex ([\w-]+)", text):
            assert sub in COMMANDS, (path.name, sub)
        for script in re.findall(r"\btools/[\w/]+\.(?:py|sh)\b", text):
            assert (root / script).is_file(), (path.name, script)
