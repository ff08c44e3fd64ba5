"""What a build is made from: maps of input -> sha256, and the fingerprint that keys a build by them.

:func:`hand_inputs` is the one account of a hand's inputs (its YAML text, its URDFs and, for what is simulated,
every mesh file they reference). Retarget nets and labels (:func:`crossdex.retarget.inputs.net_inputs`) and
captured start states (:func:`crossdex.envs.start_states.bank_inputs`) record :func:`inputs_fingerprint` of their
inputs and are not reused once it differs.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from crossdex.errors import AssetError
from crossdex.hands import load_hand, registry
from crossdex.paths import asset_root
from crossdex.shipped import file_sha256


def file_input_sha256(path: Path, what: str) -> str:
    """The sha256 of input file ``path``; an unreadable one raises :class:`AssetError` naming ``what`` it is."""
    try:
        return file_sha256(path)
    except OSError as exc:
        raise AssetError(f"{what} {path} cannot be read ({exc.strerror or exc}): an input of a build") from exc


def hand_inputs(hand: str, meshes: bool = False) -> dict[str, str]:
    """Input -> sha256 of ``hand``: its YAML text (``cfg/hands/<hand>.yaml``), its arm+hand and hand URDFs (relative
    to the asset root) and, with ``meshes``, every mesh file the URDFs reference."""
    from crossdex.scene.urdf import mesh_files

    cfg = load_hand(hand)
    yaml = registry.HANDS_DIR / f"{hand}.yaml"
    inputs = {f"cfg/hands/{hand}.yaml": hashlib.sha256(yaml.read_text().encode()).hexdigest()}
    root = asset_root()
    urdfs = list(dict.fromkeys((cfg.urdf, cfg.hand_urdf)))
    for rel in urdfs:
        inputs[rel] = file_input_sha256(root / rel, "URDF")
    if meshes:
        for rel in urdfs:
            for mesh in mesh_files(root / rel):
                name = mesh.relative_to(root).as_posix() if mesh.is_relative_to(root) else str(mesh)
                inputs.setdefault(name, file_input_sha256(mesh, "mesh"))
    return inputs


def inputs_fingerprint(inputs: dict[str, str]) -> str:
    """The sha256 of an inputs map (a card's or a build's ``inputs_sha256``)."""
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


def changed_inputs(card: dict, inputs: dict[str, str]) -> list[str]:
    """The inputs that differ between a card's ``inputs`` and ``inputs``; all of them if the card lists none."""
    recorded = card.get("inputs")
    if not isinstance(recorded, dict):
        return list(inputs)
    return [name for name in dict.fromkeys([*inputs, *recorded]) if recorded.get(name) != inputs.get(name)]
