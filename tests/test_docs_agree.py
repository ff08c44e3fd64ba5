"""The reference docs say what the code does: docs/training.md's tables of ``crossdex teacher`` options and of make
variables name every option and give the defaults that the parser and the Makefile hold."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from crossdex.cli import main, parse

ROOT = Path(__file__).resolve().parents[1]
TRAINING = ROOT / "docs" / "training.md"


def table_after(heading: str) -> list[list[str]]:
    """The cells of the first Markdown table after ``heading`` in docs/training.md (header and rule dropped)."""
    text = TRAINING.read_text().split(heading, 1)[1]
    rows = re.search(r"((?:^\|.*\n)+)", text, re.M)[1].splitlines()[2:]
    return [[cell.strip() for cell in row.strip("|").split("|")] for row in rows]


def literal(cell: str) -> str | None:
    """A default cell that is a value (``8192``, ```own,official```, ``off``, ``none``), else ``None`` (prose)."""
    cell = cell.strip()
    if m := re.fullmatch(r"`([^`\s]+)`|(-?\d+(?:\.\d+)?)|(off|none)", cell):
        return next(g for g in m.groups() if g is not None)
    return None


def as_text(value: object) -> str:
    if value is None or value in ({}, [], ()):
        return "none"
    if value is False:
        return "off"
    if isinstance(value, (list, tuple)):
        return ",".join(map(str, value))
    return str(value)


def test_every_teacher_option_is_documented_with_its_default(capsys):
    with pytest.raises(SystemExit):
        main(["teacher", "--help"])
    options = set(re.findall(r"^\s+(?:-\w, )?(--[a-z][\w-]*)", capsys.readouterr().out, re.M)) - {"--help"}
    rows = table_after("## `crossdex teacher` options")
    documented = {opt for row in rows for opt in re.findall(r"`(--[a-z][\w-]*)", row[0])}
    assert options <= documented, f"undocumented options: {sorted(options - documented)}"
    defaults, _ = parse(["teacher", "--object", "025_mug"])
    checked = 0
    for option_cell, default_cell, _ in rows:
        value = literal(default_cell)
        names = re.findall(r"`--([a-z][\w-]*)", option_cell)
        if value is None or len(names) != 1:
            continue
        assert as_text(getattr(defaults, names[0].replace("-", "_"))) == value, option_cell
        checked += 1
    assert checked >= 10  # the literal defaults are most of the table


@pytest.mark.skipif(shutil.which("make") is None, reason="no make")
def test_make_variable_defaults_reach_the_commands():
    """Each plain default of the make-variable table shows up as its option in ``make -n <target>``."""
    checked, target = 0, None
    for row in table_after("### Make variables"):
        target = row[0].strip("`") or target
        names = re.findall(r"`([A-Z][A-Z_]*)`", row[1])
        values = [v.strip().strip("`") for v in row[2].split(",")] if len(names) > 1 else [row[2].strip("`")]
        flags = re.findall(r"`(--[a-z][\w-]*)", row[3])
        if not re.fullmatch(r"`[^`]+`(?:, `[^`]+`)*", row[3]) or not len(flags) == len(names) == len(values):
            continue
        plain = [(f, v) for f, v in zip(flags, values) if re.fullmatch(r"[\w.,-]+", v) and v != "unset"]
        if not plain:
            continue
        out = subprocess.run(["make", "-n", target, "DEVICE=cpu", "CKPT=x"], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout
        for flag, value in plain:
            assert f"{flag} {value}" in out, f"make {target}: docs say {flag} {value}; make -n runs {out.strip()}"
            checked += 1
    assert checked >= 4
