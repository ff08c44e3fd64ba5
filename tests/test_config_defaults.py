"""One source of truth for every default: each cfg/*.yaml that a dataclass reads holds exactly the dataclass's
defaults, so code that builds a config without the file (tests, library users) gets what the commands get."""

from __future__ import annotations

import dataclasses

import pytest

from crossdex.envs.config import GraspEnvCfg, load_env_cfg
from crossdex.objects.catalog import ObjectsCfg, load_objects_cfg
from crossdex.rl.dagger import DaggerCfg, load_dagger_cfg
from crossdex.rl.finetune import FinetuneCfg, load_finetune_cfg
from crossdex.scene.config import SceneCfg, load_scene_cfg


@pytest.mark.parametrize(("cls", "load"), [(GraspEnvCfg, load_env_cfg), (SceneCfg, load_scene_cfg),
                                           (ObjectsCfg, load_objects_cfg), (DaggerCfg, load_dagger_cfg),
                                           (FinetuneCfg, load_finetune_cfg)], ids=lambda x: getattr(x, "__name__", ""))
def test_the_yaml_holds_the_dataclass_defaults(cls, load):
    from_file, defaults = load(), cls()
    differ = {f.name: (getattr(from_file, f.name), getattr(defaults, f.name)) for f in dataclasses.fields(cls)
              if getattr(from_file, f.name) != getattr(defaults, f.name)}
    assert not differ, f"{cls.__name__}: the YAML and the dataclass differ (yaml, dataclass): {differ}"
