"""Benchmark the grasp env: env steps/s (random actions, retarget net, observations and reward included) and
physics-only steps/s of the same worlds. One ``env_bench`` JSON per env count and variant into docs/results/.

    python tools/bench_env.py --envs 8192,16384 --device cuda:0
    python tools/bench_env.py --envs 16 --device cpu --steps 20
    python tools/bench_env.py --envs 8192 --variant --variant substeps=2 --variant stream_per_model=true
    python tools/bench_env.py --envs 8192 --object 025_mug --env arm_action=cartesian start_state_fraction=0.5
    python tools/bench_env.py --envs 8192 --object 025_mug --scenario grasp --breakdown   # what training sees

Each ``--variant`` (scene overrides on top of ``--scene``; none: the defaults) is measured in the same process, so
MuJoCo Warp compiles its kernels once for the whole comparison.
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

import torch

from crossdex.config import parse_overrides
from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.envs.rewards import lifted, reward_terms
from crossdex.errors import CrossDexError, run_command
from crossdex.hands import resolve_hands
from crossdex.objects.catalog import resolve_scene_objects
from crossdex.results import write_result
from crossdex.scene.config import load_scene_cfg
from crossdex.sim.phase_timing import phase_times


# The scenario training spends its time in: every world reset into a captured grasp (tools/capture_start_states.py),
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


def bench(num_envs: int, objects: list[str], args: argparse.Namespace, scene: dict) -> Path:
    grasp = GRASP_SCENARIO if args.scenario == "grasp" else {}
    cfg = load_env_cfg(num_envs=num_envs, hands=resolve_hands(args.hands), objects=objects, device=args.device,
                       allow_standin_retarget=True, student_obs=args.student, **{**grasp, **args.env_overrides})
    env = GraspEnv(cfg, scene=load_scene_cfg(**scene))
    standin = [i for i, r in enumerate(env.retargeters) if type(r).__name__ == "StandInRetarget"]
    for i in standin:  # measure the cost of a real network even where none is trained yet
        env.retargeters[i] = random_net(env.groups[i].num_dof, env.device)
    noise = torch.rand(args.steps, num_envs, env.num_actions, device=env.device) * 2 - 1
    if args.scenario == "grasp":  # the grasp's captured action (below) plus a little noise: hold what it holds
        noise *= GRASP_ACTION_NOISE
    overflow = torch.zeros((), device=env.device)  # world-steps that dropped contacts or constraints
    solver_limit = torch.zeros((), device=env.device)  # share of worlds at the solver's iteration limit, summed

    hold = env.actions.clone()  # after the first reset: each world's captured grasp action (zero arm twist)

    def actions(t: int) -> torch.Tensor:
        return hold + noise[t] if args.scenario == "grasp" else noise[t]

    with torch.no_grad():
        for t in range(args.warmup):  # JIT, graph capture
            env.step(actions(t % args.steps))
        sync(env)
        t0 = time.perf_counter()
        for t in range(args.steps):
            log = env.step(actions(t))[3]["log"]
            overflow += log["Env/buffer_overflow"]
            solver_limit += log["Env/solver_limit"]
        sync(env)
        env_time = time.perf_counter() - t0
        occupancy = contact_counts(env)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            env.step_physics()
        sync(env)
        physics_time = time.perf_counter() - t0
        breakdown = step_breakdown(env, actions(0)) if args.breakdown else None
    substeps = env.scene.substeps
    metrics = {
        "envs": num_envs,
        "hands": [h.name for h in env.hands],
        "object": ",".join(objects),
        "student_obs": args.student,
        "physics_substeps": substeps,
        "env_steps_per_s": round(num_envs * args.steps / env_time, 1),
        "physics_steps_per_s": round(num_envs * args.steps * substeps / physics_time, 1),
        "physics_control_steps_per_s": round(num_envs * args.steps / physics_time, 1),
        "env_over_physics": round(physics_time / env_time, 3),
        "gpu_mem_gib": gpu_memory_gib(args.device),
        "random_retarget_nets": [env.hands[i].name for i in standin],
        "scenario": args.scenario,
        "contacts_per_world": occupancy["contacts"],
        "constraints_per_world": occupancy["constraints"],
        "solver_limit_share": round(float(solver_limit) / args.steps, 4),
        "buffer_overflow_world_steps": int(overflow),
        "buffers": env.buffers.report(),  # peak usage under random actions (grasps make more contacts)
    }
    if breakdown is not None:
        metrics["breakdown_ms_per_step"] = breakdown
    if env.step_graph is not None:  # scene step_graph: how many graphs were replayed, or why none could be
        metrics["step_graphs"], metrics["step_graph_failed"] = env.step_graph.num_graphs, env.step_graph.failed
    config = {"steps": args.steps, "warmup": args.warmup, "nconmax": env.scene.nconmax, "njmax": env.scene.njmax,
              "timestep": env.scene.timestep, "cone": env.scene.cone, "solver_iterations": env.scene.solver_iterations,
              "ls_iterations": env.scene.ls_iterations, "stream_per_model": env.scene.stream_per_model,
              "step_graph": env.scene.step_graph, "scene_overrides": scene, "env_overrides": args.env_overrides}
    tag = variant_tag({**({"scenario": "grasp"} if args.scenario == "grasp" else {}), **args.env_overrides, **scene})
    path = write_result("env_bench", f"{num_envs}envs" + (f"-{tag}" if tag else ""), metrics, config, device=args.device,
                        wall_s=env_time + physics_time, out_dir=args.results_dir)
    print(metrics, "->", path, flush=True)
    env.close()
    return path


def env_counts(text: str) -> list[int]:
    """``--envs``: comma-separated positive env counts (``8192,16384``)."""
    try:
        counts = [int(x) for x in text.split(",")]
    except ValueError:
        counts = []
    if not counts or min(counts) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of positive env counts")
    return counts


def main(argv: list[str] | None = None) -> list[Path]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=env_counts, default=env_counts("8192,16384"), help="env counts, comma-separated")
    p.add_argument("--hands", default="train")
    p.add_argument("--object", default="box", help="an object, several (comma-separated) or a set (ycb5, all): per-world variants")
    p.add_argument("--student", action="store_true", help="also build the student group (512-point clouds)")
    p.add_argument("--scenario", choices=["random", "grasp"], default="random",
                   help="random: random actions from the rest pose (few contacts); grasp: every world starts in a "
                        "captured grasp of its object and holds it (30-50 contacts, what training sees; needs "
                        "make start-states OBJ=...)")
    p.add_argument("--breakdown", action="store_true",
                   help="also time the parts of a step one by one (actions, physics and its MuJoCo Warp phases, "
                        "reward, resets, observations)")
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--results-dir", type=Path, default=None, help="where the env_bench JSON goes (docs/results)")
    p.add_argument("--scene", nargs="*", action="extend", default=[], metavar="KEY=VALUE",
                   help="cfg/scene.yaml overrides for every measurement, e.g. substeps=2 ls_iterations=20")
    p.add_argument("--env", nargs="*", action="extend", default=[], metavar="KEY=VALUE",
                   help="cfg/env.yaml overrides for every measurement, e.g. arm_action=cartesian (a training recipe)")
    p.add_argument("--variant", nargs="*", action="append", default=None, metavar="KEY=VALUE",
                   help="one more setting to compare (scene overrides on top of --scene); repeat it")
    args = p.parse_args(argv)
    try:
        objects = resolve_scene_objects(args.object)
        base = parse_overrides(args.scene, "--scene")
        args.env_overrides = parse_overrides(args.env, "--env")
        load_env_cfg(**args.env_overrides)
        variants = [{**base, **parse_overrides(v, "--variant")} for v in (args.variant or [[]])]
        for v in variants:
            load_scene_cfg(**v)  # a bad key or value fails here, before any kernel compiles
    except CrossDexError as exc:  # a bad object, key or value: one usage line, exit status 2
        p.error(str(exc))
    return [bench(n, objects, args, scene) for scene in variants for n in args.envs]


if __name__ == "__main__":
    run_command(main)
