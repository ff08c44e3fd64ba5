"""The CUDA-graph step: on the CPU it refuses with a clear error and its outputs are copies; on a GPU a later env
captures after an earlier one is freed."""

import gc

import pytest
import torch
from tensordict import TensorDict

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.errors import ConfigError
from crossdex.rl.env_settings import env_infos, saved_env_settings
from crossdex.scene.config import load_scene_cfg
from crossdex.sim.step_graph import StepGraph, copy_tree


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


class _Replayed:
    """Stands in for a captured CUDA graph: replaying it runs the captured function again."""

    def __init__(self, fn):
        self.fn = fn

    def replay(self):
        self.fn()


def _cpu_step_graph(monkeypatch, fail: bool = False, generator: torch.Generator | None = None,
                    replace_generator=None) -> StepGraph:
    """A StepGraph whose capture is replaced (no CUDA here): what run() does around the capture is what is tested."""
    graph = StepGraph.__new__(StepGraph)
    graph.sims, graph.generator, graph.warmup, graph.replace_generator = [], generator, 2, replace_generator
    graph._graphs, graph._outputs, graph.calls, graph.failed = {}, {}, 0, None
    captured = []

    def capture(key, fn):
        if fail:
            if generator is not None:
                torch.rand(3, generator=generator)  # a capture draws, then fails midway
            raise RuntimeError("operation not permitted when stream is capturing\nmore")
        captured.append(key)
        graph._outputs[key] = fn()  # during a real capture nothing runs; the counter below shows the runs
        graph._graphs[key] = _Replayed(fn)

    monkeypatch.setattr(graph, "_capture", capture)
    graph.captured = captured
    return graph


def test_step_graph_warms_up_captures_once_per_key_and_hands_out_copies(monkeypatch):
    graph = _cpu_step_graph(monkeypatch)
    out = torch.zeros(())

    def step():
        out.add_(1.0)
        return {"value": out}

    results = [graph.run("a", step) for _ in range(4)] + [graph.run("b", step)]
    assert graph.captured == ["a", "b"] and graph.num_graphs == 2
    assert results[0]["value"] is out  # warm-up: the eager result itself
    assert results[2]["value"] is not out  # a replay: a copy, which later steps do not change
    assert [float(r["value"]) for r in results[2:]] == [4.0, 5.0, 7.0]


def test_a_failed_capture_is_reported_and_the_steps_go_on_eagerly(monkeypatch, capsys):
    graph = _cpu_step_graph(monkeypatch, fail=True)
    calls = []
    for _ in range(4):
        graph.run("a", lambda: calls.append(1))
    assert len(calls) == 4 and graph.num_graphs == 0
    assert graph.failed == "RuntimeError: operation not permitted when stream is capturing"
    assert capsys.readouterr().out.count("step_graph: capture failed") == 1


def test_a_failed_capture_hands_the_env_a_fresh_generator_with_the_state_from_before(monkeypatch):
    gen = torch.Generator().manual_seed(3)
    expected = torch.rand(4, generator=torch.Generator().manual_seed(3))
    handed = []
    graph = _cpu_step_graph(monkeypatch, fail=True, generator=gen, replace_generator=handed.append)
    for _ in range(3):
        graph.run("a", lambda: None)
    assert len(handed) == 1 and handed[0] is graph.generator and handed[0] is not gen
    torch.testing.assert_close(torch.rand(4, generator=handed[0]), expected)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_an_env_captures_its_step_after_an_earlier_env_is_freed():
    """Freeing an env must not take Warp's handle of the shared stream from the models of the next one."""
    cfg = load_env_cfg(num_envs=4, hands=["allegro"], objects=["box"], allow_standin_retarget=True, device="cuda:0")
    first = GraspEnv(cfg)
    env = GraspEnv(cfg, scene=load_scene_cfg(step_graph=True))  # built while the first still lives (as a loop does)
    first.close()
    del first
    gc.collect()
    for _ in range(env.step_graph.warmup + 3):
        env.step(torch.zeros(4, env.num_actions, device="cuda:0"))
    assert env.step_graph.failed is None and env.step_graph.num_graphs == 1
