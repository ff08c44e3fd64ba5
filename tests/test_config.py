"""Strict YAML loading: the project's cfg/ defaults are read once per process, other files every time."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

import crossdex.config as config
from crossdex.errors import ConfigError


@dataclass(frozen=True)
class Settings:
    ratio: float = 0.5
    count: int = 1
    flag: bool = False
    name: str = "a"
    sizes: tuple[float, ...] = ()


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


@pytest.mark.parametrize("data, message", [
    ({"ratio": "abc"}, r"^cfg/x.yaml.ratio: expected a number, got 'abc'$"),
    ({"ratio": True}, r"^cfg/x.yaml.ratio: expected a number, got True$"),
    ({"count": 2.5}, r"^cfg/x.yaml.count: expected an integer, got 2.5$"),
    ({"flag": "yes please"}, r"^cfg/x.yaml.flag: expected true or false, got 'yes please'$"),
    ({"name": 3}, r"^cfg/x.yaml.name: expected a string, got 3$"),
    ({"sizes": [1.0, "big"]}, r"^cfg/x.yaml.sizes\[1\]: expected a number, got 'big'$"),
])
def test_a_setting_of_the_wrong_kind_is_a_one_line_error(data, message):
    """Command-line overrides (``--env fall_height=abc``) reach the dataclasses through from_dict."""
    with pytest.raises(ConfigError, match=message):
        config.from_dict(Settings, data, where="cfg/x.yaml")
    assert config.from_dict(Settings, {"ratio": 1, "count": 3, "sizes": [2, 0.5]}) == Settings(1.0, 3, sizes=(2.0, 0.5))
