"""The CUDA-graph step's CPU-checkable parts: it refuses the CPU with a clear error, its outputs are copies."""

import pytest
import torch
from tensordict import TensorDict

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.errors import ConfigError
from crossdex.rl.env_settings import env_infos, saved_env_settings
from crossdex.scene.config import load_scene_cfg
from crossdex.sim.step_graph import copy_tree


def test_copy_tree_clones_every_tensor_and_keeps_the_structure():
    obs = TensorDict({"policy": torch.ones(2, 3)}, batch_size=[2])
    tree = (obs, torch.zeros(2), {"log": {"a": torch.tensor(1.0)}, "n": 3})
    out = copy_tree(tree)
    assert isinstance(out, tuple) and isinstance(out[0], TensorDict) and out[2]["n"] == 3
    obs["policy"].add_(1.0)
    tree[1].add_(5.0)
    tree[2]["log"]["a"].add_(1.0)
    assert (out[0]["policy"] == 1.0).all() and (out[1] == 0.0).all() and out[2]["log"]["a"] == 1.0


def small_env(**scene) -> GraspEnv:
    cfg = load_env_cfg(num_envs=2, hands=["allegro"], objects=["box"], allow_standin_retarget=True, device="cpu")
    return GraspEnv(cfg, scene=load_scene_cfg(**scene))


def test_step_graph_is_refused_on_the_cpu():
    with pytest.raises(ConfigError, match="scene step_graph needs a CUDA device"):
        small_env(step_graph=True)


def test_step_graph_is_a_scene_setting_a_checkpoint_does_not_keep():
    """A GPU run's speed settings do not follow its checkpoint to a CPU evaluation (or refuse a resume)."""
    infos = env_infos(small_env(stream_per_model=True))
    assert "step_graph" not in infos["scene_cfg"] and "stream_per_model" not in infos["scene_cfg"]
    old = {**infos, "scene_cfg": {**infos["scene_cfg"], "stream_per_model": True, "step_graph": True}}
    assert "step_graph" not in saved_env_settings(old)[1]
