"""What a retarget net and its labels are built from, and the fingerprint that keys them.

:func:`net_inputs` maps each input to its sha256: the hand's YAML text (cfg/hands), its arm+hand and hand URDFs
(relative to the asset root), the GRAB eigengrasp file of ``k``; then ``k`` and the objective themselves. The
retargeting kinematics read link frames from the URDFs only, so mesh files are not inputs. A net's card and a
label set both record :func:`inputs_fingerprint` of these inputs; one built from other inputs is not reused.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from crossdex.errors import AssetError
from crossdex.hands import load_hand, registry
from crossdex.human.eigengrasp import grab_eigengrasp_file
from crossdex.paths import asset_root
from crossdex.shipped import file_sha256


def _file_sha256(path: Path, what: str) -> str:
    try:
        return file_sha256(path)
    except OSError as exc:
        raise AssetError(f"{what} {path} cannot be read ({exc.strerror or exc}): an input of the retarget net") from exc


def net_inputs(hand: str, k: int = 9, objective: str = "dexpilot") -> dict[str, str]:
    """Input -> sha256 of what a retarget net (and its labels) of ``hand`` depends on; ``k`` and ``objective``
    enter as themselves."""
    cfg = load_hand(hand)
    yaml = registry.HANDS_DIR / f"{hand}.yaml"
    inputs = {f"cfg/hands/{hand}.yaml": hashlib.sha256(yaml.read_text().encode()).hexdigest()}
    for rel in dict.fromkeys((cfg.urdf, cfg.hand_urdf)):
        inputs[rel] = _file_sha256(asset_root() / rel, "URDF")
    eigen = grab_eigengrasp_file(k)
    inputs[f"eigengrasps/{eigen.name}"] = _file_sha256(eigen, "eigengrasp file")
    return inputs | {"k": str(k), "objective": objective}


def inputs_fingerprint(inputs: dict[str, str]) -> str:
    """The sha256 of :func:`net_inputs` (a card's ``inputs_sha256``)."""
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


def changed_inputs(card: dict, inputs: dict[str, str]) -> list[str]:
    """The inputs that differ between a card's ``inputs`` and ``inputs``; all of them if the card lists none."""
    recorded = card.get("inputs")
    if not isinstance(recorded, dict):
        return list(inputs)
    return [name for name in dict.fromkeys([*inputs, *recorded]) if recorded.get(name) != inputs.get(name)]
