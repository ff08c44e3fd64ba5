"""Per hand: scene compile time, model sizes, actuated / coupled joints, and the MuJoCo Warp step time.

Writes one ``scene_bench`` JSON (docs/results/) with, per hand, the MjSpec build + compile time of the arm + hand +
table + object scene, joint / actuator / geom counts, and the time of one batched control step (``substeps``
physics steps + kinematics) for ``--worlds`` worlds on ``--device`` after a warm-up (the first step JIT-compiles).

    python tools/bench_scenes.py --worlds 16 --device cpu --object box
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from crossdex.errors import run_command
from crossdex.hands import hand_names, load_hand
from crossdex.results import write_result
from crossdex.scene.builder import build_scene_spec
from crossdex.scene.config import load_scene_cfg
from crossdex.sim import WarpSim


def bench_hand(hand: str, obj: str, worlds: int, steps: int, device: str) -> dict:
    cfg = load_scene_cfg()
    t = time.perf_counter()
    spec, info = build_scene_spec(hand, obj, cfg)
    mjm = spec.compile()
    compile_s = time.perf_counter() - t
    reg = load_hand(hand)
    sim = WarpSim(mjm, worlds, substeps=cfg.substeps, nconmax=cfg.nconmax, njmax=cfg.njmax, device=device)
    t = time.perf_counter()
    sim.step()
    sim.synchronize()
    first_s = time.perf_counter() - t
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        sim.step()
        sim.synchronize()
        times.append(time.perf_counter() - t)
    collision = int(sum(1 for g in range(mjm.ngeom) if mjm.geom_contype[g] or mjm.geom_conaffinity[g]))
    return {"compile_s": round(compile_s, 3), "actuated": len(reg.actuated_joints), "coupled": len(reg.coupled_joints),
            "dof": reg.num_dof, "nq": int(mjm.nq), "nu": int(mjm.nu), "neq": int(mjm.neq), "ngeom": int(mjm.ngeom),
            "collision_geoms": collision, "first_step_s": round(first_s, 2),
            "step_ms_median": round(1e3 * float(np.median(times)), 2),
            "step_ms_min": round(1e3 * float(np.min(times)), 2)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hands", default="all")
    p.add_argument("--object", default="box")
    p.add_argument("--worlds", type=int, default=16)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--device", default="cpu")
    args = p.parse_args()
    hands = hand_names() if args.hands == "all" else args.hands.split(",")
    t0 = time.time()
    per_hand = {}
    for hand in hands:
        per_hand[hand] = bench_hand(hand, args.object, args.worlds, args.steps, args.device)
        print(hand, per_hand[hand], flush=True)
    cfg = load_scene_cfg()
    config = {"hands": hands, "object": args.object, "worlds": args.worlds, "steps": args.steps,
              "substeps": cfg.substeps, "timestep": cfg.timestep, "nconmax": cfg.nconmax, "njmax": cfg.njmax}
    path = write_result("scene_bench", f"{args.worlds}worlds-{args.device}", {"worlds": args.worlds, "hands": per_hand},
                        config, device=args.device, wall_s=time.time() - t0)
    print(f"result: {path}")


if __name__ == "__main__":
    run_command(main)
