"""Capture episode start states for ``start_state_fraction``: each hand closed around the object by the scripted grasp.

Runs the approach and closing phases of ``crossdex.grasps.scripted`` with the env's reset noise (object xy,
mount offset), ``--copies`` envs per set-back and hand, ``--rounds`` times, and keeps the states whose fingertips and
palm are near the object while it still rests on the table (``crossdex.grasps.capture``); ``--stages
pregrasp,grasp`` also keeps the open hand at grasp height, before it closes, and ``reach,approach`` the open hand on
the arm's way from the rest pose (a reverse curriculum). Writes
``<cache>/start_states/<object>/<hand>.npz``; then train with, e.g., ``--env start_state_fraction=0.5``.

    python tools/capture_start_states.py --object 025_mug --hands shadow,allegro,svh,ability
    python tools/capture_start_states.py --object 006_mustard_bottle --approach side   # a tall object
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import crossdex  # noqa: F401  (first: it picks the headless GL backend before mujoco is imported)
from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.envs.start_states import bank_inputs, parse_stages, save_start_states, start_states_path
from crossdex.errors import run_command
from crossdex.grasps.capture import capture_grasp_states, capture_steps
from crossdex.grasps.scripted import add_grasp_cli_args, approach_script, grasp_cli_inputs


def main(argv: list[str] | None = None) -> dict[str, int]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_grasp_cli_args(p, copies=8)
    p.add_argument("--rounds", type=int, default=1, help="captures from fresh resets")
    p.add_argument("--stages", default="grasp",
                   help="comma-separated: grasp (hand closed around the object), pregrasp (open, at grasp height), "
                        "approach (open, 13 cm over the object), reach (a quarter of the way from the rest pose)")
    args = p.parse_args(argv)
    t0 = time.time()
    hands, _, scene = grasp_cli_inputs(p, args)
    if args.rounds < 1:
        p.error(f"--rounds {args.rounds} must be at least 1")
    try:
        stages = parse_stages(args.stages)
    except ValueError as exc:
        p.error(str(exc))
    set_backs = args.set_backs * args.copies
    script = approach_script(args.approach, args.hand_pose)
    cfg = load_env_cfg(num_envs=len(set_backs) * len(hands), hands=hands, objects=[args.object], device=args.device,
                       allow_standin_retarget=args.allow_standin_retarget)
    # the side script's stages come after the training episodes' 300 steps: a capture episode lasts long enough
    env = GraspEnv(replace(cfg, episode_length=max(cfg.episode_length, capture_steps(script, stages))), scene=scene)
    inputs = {hand: bank_inputs(args.object, hand) for hand in hands}  # read before capturing: what it is made from
    states = capture_grasp_states(env, set_backs, script, rounds=args.rounds, stages=stages)
    kept = {}
    for hand, s in zip(hands, states):
        kept[hand] = len(s)
        tried = len(set_backs) * args.rounds * len(stages)
        if len(s):
            path = save_start_states(s, start_states_path(args.object, hand), inputs[hand])
            print(f"{hand:>8}: kept {len(s)} of {tried} grasps -> {path}")
        else:
            print(f"{hand:>8}: kept none of {tried} grasps (nothing written)")
    print(f"{time.time() - t0:.0f} s")
    return kept


if __name__ == "__main__":
    run_command(main)
