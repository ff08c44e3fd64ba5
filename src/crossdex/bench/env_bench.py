"""The env benchmark: env steps/s (actions, retarget nets, observations and reward included) and physics-only
steps/s of the same worlds, with contact and constraint counts and, asked, a breakdown of a step into its parts.
One ``env_bench`` JSON per env count and scene variant (``crossdex bench``)."""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.envs.rewards import lifted, reward_terms
from crossdex.results import write_result
from crossdex.scene.config import load_scene_cfg
from crossdex.sim.phase_timing import phase_times


@dataclass(frozen=True)
class EnvBenchSettings:
    """What one benchmark measures: the worlds (``hands``, ``objects``, ``student``, ``scenario``, ``env_overrides``
    of cfg/env.yaml), how long (``warmup`` untimed then ``steps`` timed steps) and where the JSON goes."""

    hands: list[str]
    objects: list[str]
    device: str
    scenario: str = "random"
    student: bool = False
    breakdown: bool = False
    steps: int = 200
    warmup: int = 10
    env_overrides: dict = field(default_factory=dict)
    results_dir: Path | None = None


# The scenario training spends its time in: every world reset into a captured grasp (crossdex start-states),
# the hand closed on the object, which the actions then hold (the grasp's captured action plus GRASP_ACTION_NOISE).
GRASP_SCENARIO = {"arm_action": "cartesian", "start_state_fraction": 1.0, "start_state_stages": ["grasp"]}
GRASP_ACTION_NOISE = 0.05


def random_net(n_out: int, device: torch.device) -> torch.nn.Module:
    """Same shape and cost as a trained retarget network (45 -> 512 -> 512 -> 512 -> n)."""
    layers, dims = [], [45, 512, 512, 512]
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [torch.nn.Linear(a, b), torch.nn.ReLU()]
    return torch.nn.Sequential(*layers, torch.nn.Linear(512, n_out)).to(device)


def gpu_memory_gib(device: str) -> float | None:
    if not device.startswith("cuda"):
        return None
    free, total = torch.cuda.mem_get_info(torch.device(device))
    return round((total - free) / 2**30, 3)


def sync(env: GraspEnv) -> None:
    for g in env.groups:
        g.sim.synchronize()
    if env.device.type == "cuda":
        torch.cuda.synchronize(env.device)


def variant_tag(overrides: dict) -> str:
    """A file-name tag for scene overrides: ``substeps2-stream_per_modelTrue``, ``contact_solref0.02_1.0`` ('' for
    none); letters, digits and ``._-`` only, so the name is safe in any file system and archive."""
    def text(v: object) -> str:
        return "_".join(text(x) for x in v) if isinstance(v, (list, tuple)) else str(v)

    return re.sub(r"[^A-Za-z0-9._-]", "_", "-".join(f"{k}{text(v)}" for k, v in overrides.items()))


def contact_counts(env: GraspEnv) -> dict[str, dict[str, float]]:
    """Per hand, now: contacts per world and constraint rows per world (means over the hand's worlds)."""
    out: dict[str, dict[str, float]] = {"contacts": {}, "constraints": {}}
    for g in env.groups:
        usage = g.sim.buffer_usage()
        out["contacts"][g.hand.name] = round(float(usage["contacts"]) / g.num_envs, 2)
        out["constraints"][g.hand.name] = round(float(g.sim.view(g.sim.data.nefc).float().mean()), 1)
    return out


def timed(fn, repeats: int, device: torch.device) -> float:
    """ms per call of ``fn`` (after one untimed call), the device synchronized around the loop."""
    fn()
    if device.type == "cuda":
        torch.cuda.synchronize(device)
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    if device.type == "cuda":
        torch.cuda.synchronize(device)
    return 1e3 * (time.perf_counter() - t0) / repeats


def step_breakdown(env: GraspEnv, actions: torch.Tensor, repeats: int = 20) -> dict[str, object]:
    """ms per env step of its parts, each timed alone: the actions (retarget nets included), the physics of every
    hand model (and, on CUDA, MuJoCo Warp's own phases summed over the hands: :func:`phase_times`), the state,
    reward and termination terms, a reset of every env, the observations."""
    dev = env.device
    every = torch.ones(env.num_envs, dtype=torch.bool, device=dev)

    def terms() -> None:  # what the step computes between the physics and the resets
        s = env.state()
        xy = (s["object_pos"][:, :2] - env.object_xy0).norm(dim=-1)
        lifted(s["height"], s["tip_dist"], s["palm_dist"], xy, env.cfg.reward)
        reward_terms(s["tip_dist"], s["palm_dist"], s["height"], xy, env.lift_count >= env.success_steps,
                     env.cfg.reward)

    out: dict[str, object] = {"actions": timed(lambda: env.action_map.apply(actions, None), repeats, dev),
                              "physics": timed(env.step_physics, repeats, dev),
                              "state_reward": timed(terms, repeats, dev),
                              "observations": timed(env.get_observations_after_reset, repeats, dev),
                              "reset_all": timed(lambda: env.reset_where(every), repeats, dev)}
    if dev.type == "cuda":
        phases: dict[str, float] = {}
        for g in env.groups:
            for name, ms in phase_times(g.sim).items():
                phases[name] = phases.get(name, 0.0) + ms
        out["physics_phases"] = phases
    return {k: ({n: round(t, 3) for n, t in v.items()} if isinstance(v, dict) else round(v, 3)) for k, v in out.items()}


def bench(s: EnvBenchSettings, num_envs: int, scene: dict) -> Path:
    """Measure ``num_envs`` worlds under scene overrides ``scene``; the path of the ``env_bench`` JSON written."""
    grasp = GRASP_SCENARIO if s.scenario == "grasp" else {}
    cfg = load_env_cfg(num_envs=num_envs, hands=s.hands, objects=s.objects, device=s.device,
                       allow_standin_retarget=True, student_obs=s.student, **{**grasp, **s.env_overrides})
    env = GraspEnv(cfg, scene=load_scene_cfg(**scene))
    standin = [i for i, r in enumerate(env.retargeters) if type(r).__name__ == "StandInRetarget"]
    for i in standin:  # measure the cost of a real network even where none is trained yet
        env.retargeters[i] = random_net(env.groups[i].num_dof, env.device)
    noise = torch.rand(s.steps, num_envs, env.num_actions, device=env.device) * 2 - 1
    if s.scenario == "grasp":  # the grasp's captured action (below) plus a little noise: hold what it holds
        noise *= GRASP_ACTION_NOISE
    overflow = torch.zeros((), device=env.device)  # world-steps that dropped contacts or constraints
    solver_limit = torch.zeros((), device=env.device)  # share of worlds at the solver's iteration limit, summed

    hold = env.actions.clone()  # after the first reset: each world's captured grasp action (zero arm twist)

    def actions(t: int) -> torch.Tensor:
        return hold + noise[t] if s.scenario == "grasp" else noise[t]

    with torch.no_grad():
        for t in range(s.warmup):  # JIT, graph capture
            env.step(actions(t % s.steps))
        sync(env)
        t0 = time.perf_counter()
        for t in range(s.steps):
            log = env.step(actions(t))[3]["log"]
            overflow += log["Env/buffer_overflow"]
            solver_limit += log["Env/solver_limit"]
        sync(env)
        env_time = time.perf_counter() - t0
        occupancy = contact_counts(env)
        t0 = time.perf_counter()
        for _ in range(s.steps):
            env.step_physics()
        sync(env)
        physics_time = time.perf_counter() - t0
        breakdown = step_breakdown(env, actions(0)) if s.breakdown else None
    substeps = env.scene.substeps
    metrics = {
        "envs": num_envs,
        "hands": [h.name for h in env.hands],
        "object": ",".join(s.objects),
        "student_obs": s.student,
        "physics_substeps": substeps,
        "env_steps_per_s": round(num_envs * s.steps / env_time, 1),
        "physics_steps_per_s": round(num_envs * s.steps * substeps / physics_time, 1),
        "physics_control_steps_per_s": round(num_envs * s.steps / physics_time, 1),
        "env_over_physics": round(physics_time / env_time, 3),
        "gpu_mem_gib": gpu_memory_gib(s.device),
        "random_retarget_nets": [env.hands[i].name for i in standin],
        "scenario": s.scenario,
        "contacts_per_world": occupancy["contacts"],
        "constraints_per_world": occupancy["constraints"],
        "solver_limit_share": round(float(solver_limit) / s.steps, 4),
        "buffer_overflow_world_steps": int(overflow),
        "buffers": env.buffers.report(),  # peak usage under random actions (grasps make more contacts)
    }
    if breakdown is not None:
        metrics["breakdown_ms_per_step"] = breakdown
    if env.step_graph is not None:  # scene step_graph: how many graphs were replayed, or why none could be
        metrics["step_graphs"], metrics["step_graph_failed"] = env.step_graph.num_graphs, env.step_graph.failed
    config = {"steps": s.steps, "warmup": s.warmup, "nconmax": env.scene.nconmax, "njmax": env.scene.njmax,
              "timestep": env.scene.timestep, "cone": env.scene.cone, "solver_iterations": env.scene.solver_iterations,
              "ls_iterations": env.scene.ls_iterations, "stream_per_model": env.scene.stream_per_model,
              "step_graph": env.scene.step_graph, "scene_overrides": scene, "env_overrides": s.env_overrides}
    tag = variant_tag({**({"scenario": "grasp"} if s.scenario == "grasp" else {}), **s.env_overrides, **scene})
    path = write_result("env_bench", f"{num_envs}envs" + (f"-{tag}" if tag else ""), metrics, config, device=s.device,
                        wall_s=env_time + physics_time, out_dir=s.results_dir)
    print(metrics, "->", path, flush=True)
    env.close()
    return path
