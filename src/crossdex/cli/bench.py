"""Benchmark the grasp env: env steps/s (actions, retarget nets, observations and reward included) and physics-only
steps/s of the same worlds, with contacts and constraint rows per world. One ``env_bench`` JSON per env count and
variant into docs/results/ (``--results-dir``).

    crossdex bench --envs 8192,16384 --device cuda:0
    crossdex bench --envs 16 --device cpu --steps 20
    crossdex bench --envs 8192 --variant --variant substeps=2 --variant stream_per_model=true
    crossdex bench --envs 8192 --object 025_mug --env arm_action=cartesian start_state_fraction=0.5
    crossdex bench --envs 8192 --object 025_mug --scenario grasp --breakdown   # what training sees

Each ``--variant`` (scene overrides on top of ``--scene``; none: the defaults) is measured in the same process, so
MuJoCo Warp compiles its kernels once for the whole comparison.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.bench.env_bench import EnvBenchSettings, bench
from crossdex.cli.common import add_overrides, default_device, positive_int, usage_errors
from crossdex.config import parse_overrides
from crossdex.envs import load_env_cfg
from crossdex.hands import resolve_hands
from crossdex.objects.catalog import resolve_scene_objects
from crossdex.scene.config import load_scene_cfg


def env_counts(text: str) -> list[int]:
    """``--envs``: comma-separated positive env counts (``8192,16384``)."""
    try:
        counts = [int(x) for x in text.split(",")]
    except ValueError:
        counts = []
    if not counts or min(counts) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of positive env counts")
    return counts


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--envs", type=env_counts, default=env_counts("8192,16384"), help="env counts, comma-separated")
    p.add_argument("--hands", default="train")
    p.add_argument("--object", default="box",
                   help="an object, several (comma-separated) or a set (ycb5, all): per-world variants")
    p.add_argument("--student", action="store_true", help="also build the student group (512-point clouds)")
    p.add_argument("--scenario", choices=["random", "grasp"], default="random",
                   help="random: random actions from the rest pose (few contacts); grasp: every world starts in a "
                        "captured grasp of its object and holds it (30-50 contacts, what training sees; needs "
                        "make start-states OBJ=...)")
    p.add_argument("--breakdown", action="store_true",
                   help="also time the parts of a step one by one (actions, physics and its MuJoCo Warp phases, "
                        "reward, resets, observations)")
    p.add_argument("--device", default=default_device())
    p.add_argument("--steps", type=positive_int, default=200)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--results-dir", type=Path, default=None, help="where the env_bench JSON goes (docs/results)")
    add_overrides(p, "--scene", "cfg/scene.yaml overrides for every measurement, e.g. substeps=2 ls_iterations=20")
    add_overrides(p, "--env", "cfg/env.yaml overrides for every measurement, e.g. arm_action=cartesian (a training "
                              "recipe)")
    p.add_argument("--variant", nargs="*", action="append", default=None, metavar="KEY=VALUE",
                   help="one more setting to compare (scene overrides on top of --scene); repeat it")


def run(args: argparse.Namespace) -> list[Path]:
    with usage_errors():  # a bad hand, object, key or value: one usage line, before any kernel compiles
        objects, hands = resolve_scene_objects(args.object), resolve_hands(args.hands)
        base = parse_overrides(args.scene, "--scene")
        env_overrides = parse_overrides(args.env, "--env")
        load_env_cfg(**env_overrides)
        variants = [{**base, **parse_overrides(v, "--variant")} for v in (args.variant or [[]])]
        for v in variants:
            load_scene_cfg(**v)
    s = EnvBenchSettings(hands, objects, args.device, args.scenario, args.student,
                         args.breakdown, args.steps, args.warmup, env_overrides, args.results_dir)
    return [bench(s, n, scene) for scene in variants for n in args.envs]
