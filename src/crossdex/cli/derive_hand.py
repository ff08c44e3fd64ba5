"""A new hand made from a registered one by removing fingers: its two URDFs and its YAML (``crossdex.hands.derive``).

    crossdex derive-hand --from allegro --drop ring --name allegro3 --label-slot 6

The URDFs go to ``<robots>/urdf/rm65_<name>_right.urdf`` and ``<robots>/hands/<name>_right.urdf`` (``--robots``,
default the asset pack's ``robots/``), the YAML to the registry folder (``--out``, default cfg/hands or
``CROSSDEX_HANDS``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.hands import registry
from crossdex.hands.derive import derive_hand
from crossdex.hands.slots import FINGER_ORDER
from crossdex.paths import repo_relative


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--from", dest="source", required=True, help="a registered hand")
    p.add_argument("--drop", required=True, help=f"comma-separated fingers to remove ({', '.join(FINGER_ORDER[1:])})")
    p.add_argument("--name", required=True, help="the new hand's name")
    p.add_argument("--label-slot", type=int, required=True, help="its slot of the hand label (crossdex.hands.slots)")
    p.add_argument("--split", choices=registry.SPLITS, default="test")
    p.add_argument("--robots", type=Path, default=None, help="folder for urdf/ and hands/ (default: the asset pack's)")
    p.add_argument("--out", type=Path, default=None, help="folder for the YAML (default: the registry folder)")


def run(args: argparse.Namespace) -> Path:
    drop = [f.strip() for f in args.drop.split(",") if f.strip()]
    path = derive_hand(args.source, drop, args.name, args.label_slot, args.robots, args.out, args.split)
    hand = registry._load_hand(path.resolve())
    print(f"wrote {repo_relative(path)}: {len(hand.fingertip_links)} fingers ({', '.join(hand.fingers)}), "
          f"{hand.num_actuated} actuated joints, label slot {hand.label_slot}; URDFs {hand.urdf}, {hand.hand_urdf}")
    return path
