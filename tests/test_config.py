"""Strict YAML loading: the project's cfg/ defaults are read once per process, other files every time."""

from __future__ import annotations

import subprocess
import sys

import pytest

import crossdex.config as config
from crossdex.errors import ConfigError
from crossdex.hands import hand_names


def test_cfg_defaults_are_read_once_other_files_every_time(tmp_path, monkeypatch):
    cfg_dir = tmp_path / "cfg"
    cfg_dir.mkdir()
    monkeypatch.setattr(config, "CFG_DIR", cfg_dir)
    monkeypatch.setattr(config, "_FIRST_READ", {})
    defaults, other = cfg_dir / "env.yaml", tmp_path / "experts.yaml"
    for path in (defaults, other):
        path.write_text("a: 1\n")
        assert config.read_yaml(path) == {"a": 1}
        path.write_text("a: 1\nnew_key: 2\n")  # edited while the process runs
    assert config.read_yaml(defaults) == {"a": 1}  # the defaults this process started with
    assert config.read_yaml(other) == {"a": 1, "new_key": 2}
    config.read_yaml(defaults)["a"] = 5  # callers may change what they get
    assert config.read_yaml(defaults) == {"a": 1}


def test_missing_or_non_mapping_yaml_is_a_one_line_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        config.read_yaml(tmp_path / "nope.yaml")
    bad = tmp_path / "list.yaml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="must hold a mapping, got list"):
        config.read_yaml(bad)


@pytest.mark.parametrize("argv, message", [
    (["--object", "025_mugg"], "error: unknown object '025_mugg'; valid: 004_sugar_box"),
    (["--object", "025_mug", "--hands", "leapp"], f"error: unknown hand 'leapp'; valid: {', '.join(hand_names())}"),
    (["--object", "025_mug", "--env", "bogus_key=1"], "error: cfg/env.yaml: unknown key 'bogus_key'; valid keys:"),
])
def test_command_with_bad_input_exits_with_one_error_line(argv, message):
    """The commands users run end on bad input with one ``error: ...`` line and a non-zero status, no traceback."""
    run = subprocess.run([sys.executable, "-m", "crossdex.rl.train_teacher", "--envs", "16", "--iters", "1",
                          "--device", "cpu", *argv], capture_output=True, text=True, timeout=300)
    lines = [line for line in run.stderr.splitlines() if line.strip() and "Warning" not in line]
    assert run.returncode != 0
    assert "Traceback" not in run.stderr
    assert lines[-1].startswith(message), run.stderr[-2000:]
