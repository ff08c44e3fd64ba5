"""The rsl-rl training configuration (``cfg/ppo.yaml``) as the dict rsl-rl's runners expect."""

from __future__ import annotations

import copy
from typing import Any

from crossdex.config import read_yaml
from crossdex.errors import ConfigError
from crossdex.paths import CFG_DIR

SECTIONS = ("minibatch_size", "runner", "algorithm", "actor", "critic")


def apply_dotted_overrides(data: dict[str, Any], overrides: dict[str, Any], where: str) -> None:
    """Set ``{"actor.distribution_cfg.init_std": 0.2}``-style overrides in ``data`` in place; every key on the path
    must already exist (a typo is an error naming the valid keys at that level)."""
    for dotted, value in overrides.items():
        node, parts = data, dotted.split(".")
        for depth, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                level = ".".join(parts[:depth]) or "the top level"
                valid = ", ".join(sorted(node)) if isinstance(node, dict) else "none (not a section)"
                raise ConfigError(f"{where}: unknown key {dotted!r}; valid keys at {level}: {valid}")
            if depth == len(parts) - 1:
                node[part] = value
            node = node[part]


def load_train_cfg(num_envs: int, name: str = "ppo.yaml", overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Flatten ``runner`` into the top level (rsl-rl's layout) and derive ``num_mini_batches``; ``overrides``
    (dotted keys, e.g. ``{"actor.distribution_cfg.init_std": 0.2}``) change ``cfg/<name>`` first."""
    data = read_yaml(CFG_DIR / name)
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"cfg/{name}: unknown key {unknown[0]!r}; valid keys: {', '.join(SECTIONS)}")
    apply_dotted_overrides(data, overrides or {}, f"cfg/{name}")
    cfg = copy.deepcopy(data["runner"])
    for key in ("algorithm", "actor", "critic"):
        cfg[key] = copy.deepcopy(data[key])
    samples = num_envs * int(cfg["num_steps_per_env"])
    cfg["algorithm"]["num_mini_batches"] = max(1, samples // int(data["minibatch_size"]))
    return cfg


RECIPE_SECTIONS = ("env", "scene", "ppo")


def recipe_names() -> list[str]:
    """The training recipes in ``cfg/recipes/`` (file names without ``.yaml``)."""
    return sorted(p.stem for p in (CFG_DIR / "recipes").glob("*.yaml"))


def load_recipe(name: str) -> dict[str, dict[str, Any]]:
    """``cfg/recipes/<name>.yaml``: ``{"env": ..., "scene": ..., "ppo": ...}`` overrides (each a mapping, possibly
    empty) of a training recipe that is not the paper's; an unknown name or section raises :class:`ConfigError`."""
    path = CFG_DIR / "recipes" / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"unknown recipe {name!r}; valid: {', '.join(recipe_names()) or 'none'} (cfg/recipes/)")
    data = read_yaml(path)
    unknown = sorted(set(data) - set(RECIPE_SECTIONS))
    if unknown:
        raise ConfigError(f"cfg/recipes/{name}.yaml: unknown section {unknown[0]!r}; valid: "
                          f"{', '.join(RECIPE_SECTIONS)}")
    out = {}
    for section in RECIPE_SECTIONS:
        value = data.get(section) or {}
        if not isinstance(value, dict):
            raise ConfigError(f"cfg/recipes/{name}.yaml: {section} must be a mapping of overrides, not {value!r}")
        out[section] = dict(value)
    return out
