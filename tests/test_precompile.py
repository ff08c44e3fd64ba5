"""Compiling several models' kernels together (crossdex.sim.precompile): the record pass launches nothing, finds every
module the real step loads, and the models then step exactly as models set up one by one."""

from __future__ import annotations

import torch
import warp as wp
from conftest import compiled_scene
from warp._src.context import Module

from crossdex.scene.config import load_scene_cfg
from crossdex.sim import WarpSim
from crossdex.sim.precompile import load_order, recording_loads, setup_together

NWORLD = 4


@wp.kernel
def _fill_ones(out: wp.array(dtype=float)):
    out[wp.tid()] = 1.0


def test_recording_launches_nothing_and_notes_the_module():
    original_query, original_load = wp.get_suggested_block_size, Module.load
    out = wp.zeros(8, dtype=float, device="cpu")
    requests: set = set()
    with recording_loads(requests):
        wp.launch(_fill_ones, dim=8, inputs=[out], device="cpu")
    assert out.numpy().sum() == 0.0
    assert [(m, dev) for m, dev, _ in requests] == [(_fill_ones.module, "cpu")]
    wp.launch(_fill_ones, dim=8, inputs=[out], device="cpu")  # the patch is gone: launches run again
    assert out.numpy().sum() == 8.0
    assert wp.get_suggested_block_size is original_query and Module.load is original_load


def test_load_order_is_a_permutation_that_differs_between_processes():
    requests = {(_fill_ones.module, "cpu", b) for b in range(1, 41)}
    first, again, other = load_order(requests, 11), load_order(requests, 11), load_order(requests, 12)
    assert sorted(first, key=lambda r: r[2]) == sorted(requests, key=lambda r: r[2])
    assert first == again and first != other  # one order per process id


def _make_sims(defer: bool) -> list[WarpSim]:
    cfg = load_scene_cfg()
    sims = []
    for hand in ("allegro", "ability"):
        mjm, _ = compiled_scene(hand, "box")
        sims.append(WarpSim(mjm, NWORLD, substeps=cfg.substeps, nconmax=cfg.nconmax, njmax=cfg.njmax,
                            device="cpu", defer_setup=defer))
    return sims


def _step(sims: list[WarpSim], steps: int) -> list[torch.Tensor]:
    for sim in sims:
        sim.view(sim.data.ctrl)[:, 0] = torch.linspace(-0.3, 0.3, NWORLD)
    for _ in range(steps):
        for sim in sims:
            sim.step()
    return [sim.view(sim.data.qpos).clone() for sim in sims]


def test_setup_together_loads_every_module_of_the_step(monkeypatch):
    sims = _make_sims(defer=True)
    report = setup_together(sims, workers=2)
    assert report is not None and report.modules > 10 and report.workers == 2
    # The real step asks only for module variants already loaded: nothing compiles after the record pass.
    missing = []
    original = Module.load

    def spy(module, device, block_dim=None, *args, **kwargs):
        if (wp.get_device(device).context, block_dim) not in module.execs:
            missing.append(module.name)
        return original(module, device, block_dim, *args, **kwargs)

    monkeypatch.setattr(Module, "load", spy)
    together = _step(sims, 5)
    monkeypatch.undo()
    assert missing == []
    # ... and the record pass left no trace in the data: the same steps as models set up the usual way.
    one_by_one = _step(_make_sims(defer=False), 5)
    for a, b in zip(together, one_by_one):
        assert torch.isfinite(a).all()
        torch.testing.assert_close(a, b)
