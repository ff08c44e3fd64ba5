"""The README's first command (``make demo``): build one object and one hand, roll the batched env out on the CPU.

1. convex-decomposes the object with CoACD (cached) and compiles the hand's scene;
2. runs ``--envs`` worlds of MuJoCo Warp on device "cpu" for ``--steps`` control steps with random actions;
3. writes ``runs/results/demo-<hand>-<object>-<date>.json`` (throughput, reward terms) and ``runs/img/demo.png``
   (``make publish FILES=runs/img/demo.png`` makes it the README's image).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import crossdex  # noqa: F401  (first: it picks the headless GL backend before mujoco is imported)
import mujoco
import torch

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.errors import run_command
from crossdex.objects import decompose
from crossdex.paths import output_dir
from crossdex.render import render_frame, save_png
from crossdex.results import write_result


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--hand", default="allegro")
    p.add_argument("--object", default="025_mug")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--image", type=Path, default=output_dir("img", "demo.png"))
    p.add_argument("--out-dir", type=Path, default=None, help="where the result JSON goes (default runs/results)")
    args = p.parse_args(argv)
    t0 = time.time()
    pieces = decompose(args.object)
    print(f"{args.object}: {len(pieces.paths)} convex pieces ({'cached' if pieces.cached else f'{pieces.seconds:.0f} s'})")
    env = GraspEnv(load_env_cfg(num_envs=args.envs, hands=[args.hand], objects=[args.object], device="cpu",
                                allow_standin_retarget=True))
    print(env, "(compiling MuJoCo Warp kernels on first use: a minute or two)")
    gen = torch.Generator().manual_seed(0)
    sums: dict[str, float] = {}
    t_roll = time.time()
    for _ in range(args.steps):
        _, _, _, extras = env.step(torch.rand(args.envs, env.num_actions, generator=gen) * 2 - 1)
        for k, v in extras["log"].items():
            if k.startswith("Reward/"):
                sums[k] = sums.get(k, 0.0) + float(v) / args.steps
    roll = time.time() - t_roll
    g = env.groups[0]
    d = mujoco.MjData(g.mjm)
    d.qpos[:] = g.qpos[0].numpy()
    mujoco.mj_forward(g.mjm, d)
    try:
        image = save_png(render_frame(g.mjm, d, camera="closeup"), args.image)
    except Exception as exc:  # no OpenGL here: the rollout and its result still stand
        print(f"image skipped, offscreen rendering failed: {type(exc).__name__}: {exc}")
        image = None
    metrics = {"hand": args.hand, "object": args.object, "envs": args.envs, "steps": args.steps,
               "env_steps_per_s": round(args.envs * args.steps / roll, 1), "convex_pieces": len(pieces.paths),
               "mean_reward_terms": {k: round(v, 4) for k, v in sums.items()},
               "retarget": type(env.retargeters[0]).__name__, "image": None if image is None else str(image)}
    path = write_result("demo", f"{args.hand}-{args.object}", metrics, {"device": "cpu"}, device="cpu",
                        wall_s=time.time() - t0, out_dir=args.out_dir)
    print(f"{metrics}\nresult: {path}\nimage: {image}")


if __name__ == "__main__":
    run_command(main)
