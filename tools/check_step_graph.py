"""Check ``scene step_graph`` on a GPU: the same env, seed and actions stepped eagerly and from the CUDA graph must
give the same observations, rewards and resets; also times both. One ``step_graph_check`` JSON into docs/results/.

    python tools/check_step_graph.py --envs 1024 --steps 64 --object 025_mug
    python tools/check_step_graph.py --envs 8192 --steps 64 --scene stream_per_model=true --env arm_action=cartesian

Exit status 1 if any step differs by more than ``--tol`` (GPU physics may differ in the last bits between two
runs, which chaotic contacts can grow, so the tolerance applies to the first ``--strict-steps`` compared steps and
later ones are reported only). Episodes are kept short (``--episode-length``) so resets happen inside the window.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from crossdex.config import parse_overrides
from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.errors import CrossDexError, run_command
from crossdex.hands import resolve_hands
from crossdex.objects.catalog import resolve_scene_objects
from crossdex.results import write_result
from crossdex.scene.config import load_scene_cfg


def run(env: GraspEnv, actions: torch.Tensor, untimed: int) -> tuple[list[dict[str, torch.Tensor]], float]:
    """Per step the policy observation, reward and done of every env (copied), and the seconds per step of the
    steps after the first ``untimed`` (warm-up and capture)."""
    out = []
    with torch.no_grad():
        for t, a in enumerate(actions):
            if t == untimed:
                torch.cuda.synchronize(env.device)
                t0 = time.perf_counter()
            obs, reward, done, _ = env.step(a)
            out.append({"obs": obs["policy"].clone(), "reward": reward.clone(), "done": done.clone()})
    torch.cuda.synchronize(env.device)
    return out, (time.perf_counter() - t0) / (len(actions) - untimed)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=1024)
    p.add_argument("--hands", default="train")
    p.add_argument("--object", default="025_mug")
    p.add_argument("--steps", type=int, default=64, help="steps compared; the second half is also timed")
    p.add_argument("--episode-length", type=int, default=20)
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--tol", type=float, default=1e-3)
    p.add_argument("--strict-steps", type=int, default=8, help="steps (after the eager warm-up) held to --tol")
    p.add_argument("--env", nargs="*", action="extend", default=[], metavar="KEY=VALUE", help="cfg/env.yaml overrides")
    p.add_argument("--scene", nargs="*", action="extend", default=[], metavar="KEY=VALUE", help="cfg/scene.yaml overrides")
    p.add_argument("--results-dir", type=Path, default=None)
    args = p.parse_args()
    try:
        objects = resolve_scene_objects(args.object)
        env_keys, scene_keys = parse_overrides(args.env, "--env"), parse_overrides(args.scene, "--scene")
        cfg = load_env_cfg(num_envs=args.envs, hands=resolve_hands(args.hands), objects=objects, device=args.device,
                           episode_length=args.episode_length, allow_standin_retarget=True, **env_keys)
        scenes = [load_scene_cfg(**{**scene_keys, "step_graph": flag}) for flag in (False, True)]
    except CrossDexError as exc:
        p.error(str(exc))
    if not args.device.startswith("cuda"):
        p.error(f"--device {args.device}: the check needs a CUDA device")
    if args.steps < 2 * (args.strict_steps + 4):
        p.error(f"--steps {args.steps}: give at least {2 * (args.strict_steps + 4)} (warm-up, capture and "
                f"--strict-steps {args.strict_steps} in the first half, timing in the second)")
    t_start = time.time()
    actions, results, timing, graphs, warmup, failed = None, [], [], 0, 0, None
    for scene in scenes:
        env = GraspEnv(cfg, scene=scene)
        if actions is None:  # the same random actions for both
            gen = torch.Generator(device=args.device).manual_seed(123)
            actions = torch.rand(args.steps, args.envs, env.num_actions, device=args.device, generator=gen) * 2 - 1
        steps, seconds = run(env, actions, args.steps // 2)
        results.append(steps)
        timing.append(seconds)
        if env.step_graph is not None:
            graphs, warmup, failed = env.step_graph.num_graphs, env.step_graph.warmup, env.step_graph.failed
        env.close()
    diffs = [max((a[k].float() - b[k].float()).abs().max().item() for k in ("obs", "reward", "done"))
             for a, b in zip(*results)]
    strict = diffs[warmup:warmup + args.strict_steps]
    ok = failed is None and bool(strict) and max(strict) <= args.tol
    metrics = {"envs": args.envs, "hands": resolve_hands(args.hands), "object": args.object, "steps": args.steps,
               "eager_warmup_steps": warmup, "graphs": graphs, "capture_failed": failed,
               "max_diff_per_step": [round(d, 6) for d in diffs],
               "max_diff_strict": max(strict) if strict else None, "tol": args.tol, "passed": ok,
               "eager_env_steps_per_s": round(args.envs / timing[0], 1),
               "graph_env_steps_per_s": round(args.envs / timing[1], 1)}
    path = write_result("step_graph_check", f"{args.envs}envs", metrics,
                        {"episode_length": args.episode_length, "env_overrides": env_keys,
                         "scene_overrides": scene_keys}, device=args.device, wall_s=time.time() - t_start,
                        out_dir=args.results_dir)
    print(metrics, "->", path, flush=True)
    if not ok:
        why = failed or f"graph and eager steps differ by {max(strict) if strict else 'n/a'} > {args.tol}"
        raise SystemExit(f"error: {why}")


if __name__ == "__main__":
    run_command(main)
