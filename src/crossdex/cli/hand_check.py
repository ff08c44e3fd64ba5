"""URDF sanity report of hands: masses, inertias and centres of mass against each link's geometry, joint limits and
mimic couplings (``crossdex.hands.check``). Exit status 0, findings or not; 2 for an unknown hand.

    crossdex hand-check [HAND|train|test|all ...]
"""

from __future__ import annotations

import argparse
import sys

from crossdex.errors import CrossDexError
from crossdex.hands.check import hands_report


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("hands", nargs="*", default=["all"], help="hand names, train, test or all (default)")


def run(args: argparse.Namespace) -> int:
    try:
        report = hands_report(args.hands)
    except CrossDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(report)
    return 0
