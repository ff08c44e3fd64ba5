"""The whole env step as one CUDA graph: torch ops and MuJoCo Warp kernels captured together and replayed.

With every reset drawn for every world (:class:`crossdex.envs.resets.Resets`) and no host syncs in the step, a step
is a fixed sequence of some 600-800 kernel launches. Launched one by one from Python they cost more than the physics
at 8192 envs (about 9 ms of each 14 ms step with two substeps on an H200, docs/environment.md); replayed from a graph
they cost one launch.
Torch captures the step on the env's stream; each model's Warp kernels run inline under an *external* Warp capture
(a graph cannot launch the models' own graphs while it is being captured, and Warp needs to know about the capture
for its conditional solver loop and temporary allocations). One graph per ``key``: the Python-level choices a step
makes (e.g. whether the point cloud is resampled, the success rule an evaluation set) are baked into its graph.
The env's buffers are written in place, so they stay at the addresses the graph refers to; what a step returns is
the graph's own output memory, which the next replay overwrites, so :meth:`StepGraph.run` hands out copies. A capture
that fails (an op that cannot be captured) is reported once, kept in :attr:`StepGraph.failed`, and the env goes on
stepping eagerly, so a training run does not end on it. A capture that fails midway leaves the random generator it
registered in capture mode, where an eager draw raises; the env then gets a fresh generator with the state from
before the capture (``replace_generator``).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from contextlib import ExitStack
from typing import Any

import torch
from tensordict import TensorDict

from crossdex.errors import ConfigError
from crossdex.sim.warp_sim import WarpSim


def copy_tree(value: Any) -> Any:
    """``value`` with every tensor in it cloned (dicts, lists, tuples and TensorDicts are walked)."""
    if isinstance(value, (torch.Tensor, TensorDict)):
        return value.clone()
    if isinstance(value, dict):
        return {k: copy_tree(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(copy_tree(v) for v in value)
    return value


class StepGraph:
    """Capture-and-replay of a step function on CUDA; ``run`` runs it eagerly for the first ``warmup`` calls (warp
    modules loaded, cuBLAS set up, every buffer allocated), then captures it once per key and replays."""

    def __init__(self, sims: Sequence[WarpSim], generator: torch.Generator, warmup: int = 3,
                 replace_generator: Callable[[torch.Generator], None] | None = None):
        if not sims or sims[0].wp_device.is_cpu:
            raise ConfigError("scene step_graph needs a CUDA device (the env runs on the CPU)")
        if not hasattr(torch.cuda.CUDAGraph, "register_generator_state"):
            raise ConfigError(f"scene step_graph needs torch >= 2.5 (graph-safe random generators); this is "
                              f"{torch.__version__}")
        self.sims, self.generator, self.warmup = list(sims), generator, warmup
        self.replace_generator = replace_generator
        self._graphs: dict[Hashable, torch.cuda.CUDAGraph] = {}
        self._outputs: dict[Hashable, Any] = {}
        self.calls = 0
        self.failed: str | None = None  # why a capture failed; from then on every step runs eagerly

    def run(self, key: Hashable, fn: Callable[[], Any]) -> Any:
        """``fn()``'s result: computed eagerly while warming up (or after a failed capture), else by the replay of
        ``key``'s graph (captured on first use) and copied."""
        self.calls += 1
        if self.calls <= self.warmup or self.failed is not None:
            return fn()
        if key not in self._graphs:
            state = self.generator.get_state() if self.generator is not None else None
            try:
                self._capture(key, fn)
            except Exception as exc:  # noqa: BLE001 - any capture failure: say so once and go on eagerly
                self.failed = f"{type(exc).__name__}: {(str(exc).splitlines() or [''])[0][:300]}"
                print(f"step_graph: capture failed ({self.failed}); the env steps eagerly from now on", flush=True)
                if state is not None:
                    self.generator = torch.Generator(device=self.generator.device)
                    self.generator.set_state(state)
                    if self.replace_generator is not None:
                        self.replace_generator(self.generator)
                return fn()
        self._graphs[key].replay()
        return copy_tree(self._outputs[key])

    @property
    def num_graphs(self) -> int:
        return len(self._graphs)

    def _capture(self, key: Hashable, fn: Callable[[], Any]) -> None:
        graph = torch.cuda.CUDAGraph()
        graph.register_generator_state(self.generator)
        stream = torch.cuda.current_stream(self.sims[0].torch_device)  # the env's shared stream (warp_sim)
        torch.cuda.synchronize(self.sims[0].torch_device)
        with torch.cuda.graph(graph, stream=stream, capture_error_mode="thread_local"), ExitStack() as inline:
            for sim in self.sims:
                inline.enter_context(sim.inline_kernels())
            self._outputs[key] = fn()
        self._graphs[key] = graph
