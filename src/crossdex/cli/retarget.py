"""Sample eigengrasp poses, label them with the optimizer, train each hand's retarget network (``make retarget``).

    crossdex retarget --hand shadow [--k 9] [--objective dexpilot|vector|position] [--samples 50000] [--epochs 200]
                      [--workers 1]
    crossdex retarget --publish --hand all [--k 9] [--objective dexpilot]

``--hand`` takes a name, a comma-separated list, ``train``, ``test`` or ``all``. Writes
``net-k<k>-<objective>.pt`` (state dict) and ``.json`` (card, with ``inputs_sha256``: the fingerprint of the hand's
YAML, URDFs, eigengrasp file, k and objective) to ``cache_dir("retarget", hand)``, and a ``retarget_train`` result
JSON (labelling speed, held-out error) to docs/results/. ``--publish`` trains nothing: it copies the cache's nets to
``models/retarget/<hand>/`` and enters them in ``models/manifest.json`` (``crossdex.retarget.publish``), refusing a
net built from other inputs than the current ones. Exit status 2 with one ``error:`` line for bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from crossdex.cli.common import from_args, positive_int
from crossdex.errors import CrossDexError
from crossdex.retarget.objectives import OBJECTIVES
from crossdex.retarget.optimizer import SOLVERS
from crossdex.retarget.training import RetargetSettings, train_nets


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--hand", required=True, help="hand name, comma list, train, test or all")
    p.add_argument("--k", type=int, default=9, help="eigengrasp components used for sampling (1, 3, 9, 18, 36, 45)")
    p.add_argument("--objective", default="dexpilot", help=f"one of {', '.join(OBJECTIVES)}")
    p.add_argument("--samples", type=positive_int, default=50000)
    p.add_argument("--epochs", type=positive_int, default=200)
    p.add_argument("--batch", type=positive_int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1, help="labelling processes (one thread each)")
    p.add_argument("--threads", type=int, default=1, help="torch threads of the main process")
    p.add_argument("--solver", default="osqp", help=f"QP solver, one of {', '.join(SOLVERS)}")
    p.add_argument("--device", default="cpu", help="training device")
    p.add_argument("--no-cache", action="store_true", help="relabel even if a cached data set exists")
    p.add_argument("--results-dir", type=Path, default=None, help="where the retarget_train JSON goes (docs/results)")
    p.add_argument("--no-result", action="store_true", help="write no result JSON")
    p.add_argument("--publish", action="store_true",
                   help="train nothing: ship the cache's nets in models/retarget (and models/manifest.json)")
    p.add_argument("--models-dir", type=Path, default=None, help="where --publish writes (models/)")


def run(args: argparse.Namespace) -> int:
    settings = from_args(RetargetSettings, args)
    try:
        train_nets(settings)
    except CrossDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0
