"""Ship trained retarget networks with the repository (``crossdex retarget --publish --hand all``).

:func:`publish` copies the build cache's nets (``net_paths``) to ``models/retarget/<hand>/`` with their cards, each
card carrying the fingerprint of the inputs the net was built from (``inputs``, ``inputs_sha256``), and enters them
in ``models/manifest.json`` under ``"retarget"`` (hand, k, objective, file, bytes, sha256, inputs_sha256,
fingertip_err_mm, samples). The manifest's other keys (``"models"``: teacher actors, ``crossdex.rl.model_file``)
are kept. A cache net whose card records other inputs than the current ones is refused, before anything is copied.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import torch

from crossdex.errors import AssetError
from crossdex.hands import load_hand
from crossdex.retarget import network
from crossdex.retarget.network import (
    RetargetNet,
    changed_inputs,
    inputs_fingerprint,
    net_inputs,
    net_paths,
    rebuild_hint,
    shipped_paths,
)
from crossdex.shipped import atomic_write, file_sha256, update_manifest


def _checked_cache_net(hand: str, k: int, objective: str) -> tuple[Path, dict]:
    """The cache net of ``hand`` and the card to ship with it; refuses a missing, unloadable or stale one."""
    weights, card_path = net_paths(hand, k, objective)
    if not weights.is_file():
        raise AssetError(f"cannot publish {hand}: no network in the build cache ({weights}); "
                         f"{rebuild_hint([hand], k, objective)}")
    try:
        card = json.loads(card_path.read_text())
        RetargetNet(load_hand(hand).num_dof).load_state_dict(torch.load(weights, map_location="cpu",
                                                                        weights_only=True))
    except Exception as exc:  # missing card, bad JSON, unpickling or shape errors
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise AssetError(f"cannot publish {hand}: {weights} or its card {card_path.name} is unreadable or does not "
                         f"match the hand ({msg})") from exc
    inputs = net_inputs(hand, k, objective)
    fingerprint = inputs_fingerprint(inputs)
    if card.get("inputs_sha256", fingerprint) != fingerprint:
        raise AssetError(f"cannot publish {hand}: {weights} was built from other inputs than the current ones "
                         f"({', '.join(changed_inputs(card, inputs))} changed); "
                         f"{rebuild_hint([hand], k, objective, publish=True)}")
    # a card without a fingerprint (built before cards had one) gets the current inputs' fingerprint
    return weights, {**card, "inputs": inputs, "inputs_sha256": fingerprint}


def publish(hands: list[str], k: int = 9, objective: str = "dexpilot",
            models_dir: Path | None = None) -> list[dict[str, Any]]:
    """Copy the cache nets of ``hands`` to ``models_dir/retarget`` and register them; returns the manifest entries.
    Every net is checked before the first is copied."""
    models_dir = Path(network.MODELS_DIR if models_dir is None else models_dir)
    checked = [(hand, *_checked_cache_net(hand, k, objective)) for hand in hands]
    entries = []
    for hand, weights, card in checked:
        dst, dst_card = shipped_paths(hand, k, objective, models_dir)
        dst.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(dst, lambda tmp, src=weights: shutil.copyfile(src, tmp))
        atomic_write(dst_card, lambda tmp, card=card: tmp.write_text(json.dumps(card, indent=2) + "\n"))
        entries.append({"hand": hand, "k": k, "objective": objective, "file": dst.relative_to(models_dir).as_posix(),
                        "bytes": dst.stat().st_size, "sha256": file_sha256(dst),
                        "inputs_sha256": card["inputs_sha256"],
                        "fingertip_err_mm": card.get("fingertip_err_mm"), "samples": card.get("samples")})
    update_manifest("retarget", entries, models_dir)
    return entries
