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
