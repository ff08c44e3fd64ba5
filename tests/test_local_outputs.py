"""Runs write into the local output root (``CROSSDEX_OUT``, default runs/); only ``make publish`` and
``make tables PUBLISH=1`` change docs/results, docs/img and docs/results.md."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import checkout_status, command

from crossdex.errors import CrossDexError
from crossdex.paths import output_dir
from crossdex.results import write_result


def _result(folder: Path, name: str, **fields) -> Path:
    record = {"kind": "env_bench", "command": "x", "commit": "abc", "device": "cpu", "date": "2026-12-24T10:00:00",
              "wall_s": 1.0, "metrics": {"envs": 16}, "config": {}, **fields}
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    path.write_text(json.dumps(record))
    return path


def test_results_and_runs_default_to_the_output_root(monkeypatch, tmp_path):
    monkeypatch.setenv("CROSSDEX_OUT", str(tmp_path))
    assert output_dir("teacher", "025_mug") == tmp_path / "teacher" / "025_mug"
    path = write_result("env_bench", "x", {}, {}, device="cpu", wall_s=1.0)
    assert path.parent == tmp_path / "results"


def test_make_tables_is_local_unless_published(monkeypatch, tmp_path):
    from crossdex.cli import tables

    tool = command("tables")
    published, published_md = tmp_path / "docs" / "results", tmp_path / "docs" / "results.md"
    monkeypatch.setattr(tables, "PUBLISHED_RESULTS_DIR", published)
    monkeypatch.setattr(tables, "PUBLISHED_TABLES", published_md)
    monkeypatch.setenv("CROSSDEX_OUT", str(tmp_path / "out"))
    _result(published, "env_bench-a")
    _result(tmp_path / "out" / "results", "env_bench-local")
    assert tool([]) == 0
    assert "from the 2 result files" in (tmp_path / "out" / "results.md").read_text()
    assert not published_md.exists()
    assert tool(["--publish"]) == 0
    assert "from the 1 result files" in published_md.read_text()  # the smoke run stays out of the published tables
    with pytest.raises(SystemExit):
        tool(["--publish", "--results", str(published)])


def test_publish_checks_every_file_first_and_never_replaces_a_result(monkeypatch, tmp_path, capsys):
    from crossdex import paths

    tool = command("publish")
    docs_results, docs_img = tmp_path / "docs" / "results", tmp_path / "docs" / "img"
    monkeypatch.setattr(paths, "PUBLISHED_RESULTS_DIR", docs_results)
    monkeypatch.setattr(paths, "PUBLISHED_IMG_DIR", docs_img)
    monkeypatch.setenv("CROSSDEX_OUT", str(tmp_path / "out"))
    good = _result(tmp_path / "out" / "results", "env_bench-good")
    image = tmp_path / "out" / "img" / "hands" / "leap.png"
    image.parent.mkdir(parents=True)
    image.write_bytes(b"\x89PNG")
    lacking = tmp_path / "lacking.json"
    lacking.write_text(json.dumps({"kind": "env_bench", "metrics": {}}))
    with pytest.raises(CrossDexError, match="lacks command, commit, device, date, wall_s, config"):
        tool([str(good), str(lacking)])
    assert not docs_results.exists()  # nothing copied when one file is bad
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    with pytest.raises(CrossDexError, match="not a readable result JSON"):
        tool([str(broken)])
    with pytest.raises(CrossDexError, match="valid: result .json"):
        tool([str(good), str(Path(__file__))])
    tool([str(good), str(image)])
    assert (docs_results / good.name).read_text() == good.read_text()
    assert (docs_img / "hands" / "leap.png").read_bytes() == b"\x89PNG"  # its path under runs/img/ is kept
    tool([str(good)])
    assert "already published" in capsys.readouterr().out
    _result(tmp_path / "elsewhere", good.stem, device="NVIDIA H200")
    with pytest.raises(CrossDexError, match="exists with other content"):
        tool([str(tmp_path / "elsewhere" / good.name)])


def test_render_and_tables_leave_the_checkout_unchanged(tmp_path, monkeypatch):
    monkeypatch.setenv("CROSSDEX_OUT", str(tmp_path))
    before = checkout_status()
    command("render")(["--hands", "allegro"])
    assert command("tables")([]) == 0
    assert checkout_status() == before
    assert (tmp_path / "img" / "hands" / "allegro.png").is_file() and (tmp_path / "results.md").is_file()
