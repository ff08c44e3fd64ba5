"""crossdex bench writes an env_bench result with contact counts and, asked, a step breakdown (a smoke test on
the CPU, no timing asserted); the physics phase timer flattens MuJoCo Warp's trace and refuses the CPU."""

from __future__ import annotations

import json

import pytest
from crossdex.cli import main
from crossdex.errors import ConfigError
from crossdex.sim.phase_timing import flatten_trace, phase_times



def test_bench_env_reports_contacts_and_a_breakdown(tmp_path):
    paths = main(["bench", "--device", "cpu", "--envs", "8", "--hands", "allegro,ability", "--steps", "2",
                          "--warmup", "1", "--breakdown", "--results-dir", str(tmp_path)])
    record = json.loads(paths[0].read_text())
    m = record["metrics"]
    assert record["kind"] == "env_bench" and m["scenario"] == "random" and m["env_steps_per_s"] > 0
    assert set(m["contacts_per_world"]) == set(m["constraints_per_world"]) == {"allegro", "ability"}
    assert all(v >= 0 for v in m["contacts_per_world"].values())
    parts = m["breakdown_ms_per_step"]
    assert set(parts) == {"actions", "physics", "state_reward", "observations", "reset_all"}  # no phases on the CPU
    assert all(t > 0 for t in parts.values())


def test_flatten_trace_sums_calls_and_nests_names():
    forward = {"collision": ((0.5, 0.25), {})}
    trace = {"step": ((3.0, 2.0), {"forward": ((1.5, 1.0), forward), "implicit": ((0.5,), {})})}
    assert flatten_trace(trace) == {"step": 5.0, "step/forward": 2.5, "step/forward/collision": 0.75,
                                    "step/implicit": 0.5}


def test_phase_times_refuses_the_cpu():
    class CpuSim:  # what phase_times reads first
        class wp_device:
            is_cpu = True

    with pytest.raises(ConfigError, match="need a CUDA device"):
        phase_times(CpuSim())
