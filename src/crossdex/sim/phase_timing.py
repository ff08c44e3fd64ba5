"""Where a physics step spends its GPU time: MuJoCo Warp's own event tracer around each of its functions.

MuJoCo Warp records a CUDA event pair around every function it marks (``step``, ``forward``, ``fwd_position``,
``collision``, ``make_constraint``, ``solve``, ...) while one of its event tracers is active. :func:`phase_times`
captures one model's substep loop under a tracer, replays it and reads the events of the last replay;
:func:`flatten_trace` turns the tracer's nested report into ``{"step/forward/solve": ms, ...}``, each function's
time summed over its calls in one replay (the substeps). CUDA only: the CPU has no timing events.
"""

from __future__ import annotations

import warp as wp
from mujoco_warp._src import warp_util  # the tracer is not part of MuJoCo Warp's public API

from crossdex.errors import ConfigError
from crossdex.sim.warp_sim import WarpSim

Trace = dict[str, tuple[tuple[float, ...], "Trace"]]


def flatten_trace(trace: Trace, prefix: str = "") -> dict[str, float]:
    """``{name: (per-call times in ms, sub-trace)}`` -> ``{"outer/inner": total ms}``, parents before children."""
    out: dict[str, float] = {}
    for name, (times, sub) in trace.items():
        path = f"{prefix}{name}"
        out[path] = float(sum(times))
        out.update(flatten_trace(sub, f"{path}/"))
    return out


def phase_times(sim: WarpSim, replays: int = 5) -> dict[str, float]:
    """ms per control step (``sim.substeps`` physics steps and the kinematics after them) of every traced MuJoCo
    Warp function of ``sim``'s model, from the last of ``replays`` replays of a graph captured under the tracer.
    Replaying steps the worlds, as :meth:`WarpSim.step` does."""
    if sim.wp_device.is_cpu:
        raise ConfigError("physics phase times need a CUDA device (timing events); this model is on the CPU")
    with wp.ScopedDevice(sim.wp_device), warp_util.EventTracer() as tracer:
        sim.synchronize()
        # the model's stream is Warp's current one while capturing, as in WarpSim's own captures: MuJoCo Warp
        # allocates scratch arrays inside the step, which CUDA refuses on a stream other than the capturing one
        # ("operation not permitted when stream is capturing", seen on an H100 on 2026-12-24)
        with wp.ScopedStream(sim._stream), wp.ScopedCapture(stream=sim._stream) as capture:
            sim._substeps()
        for _ in range(replays):
            wp.capture_launch(capture.graph, stream=sim._stream)
        sim.synchronize()
        return flatten_trace(tracer.trace())
