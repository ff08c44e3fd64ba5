"""Banks of episode start states captured from the scripted grasp: the hand closed around the object, not yet
lifted (and, optionally, the hand on its way there: :data:`STAGE_NAMES`), as the env reads them at reset.

An opt-in curriculum and a diagnostic (``start_state_fraction`` in cfg/env.yaml; not in the paper): a share of the
resets start from one of these states instead of the arm's rest pose, so PPO sees "hold and lift" without first
having to find a grasp. ``crossdex start-states`` captures them (:mod:`crossdex.grasps.capture`). One
``.npz`` per hand and object under ``<cache>/start_states/<object>/<hand>.npz``, read without pickle. A bank records
the fingerprint of what it was captured from (:func:`bank_inputs`: the hand's YAML, URDFs and meshes, the object's
mesh) and is refused once that differs; a bank without one (captured before banks recorded it) is read as it is.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import torch

from crossdex.errors import AssetError
from crossdex.inputs import changed_inputs, hand_inputs, inputs_fingerprint
from crossdex.paths import cache_dir


@dataclass(frozen=True)
class StartStates:
    """``n`` captured states of one hand's worlds (every array has ``n`` rows)."""

    qpos: torch.Tensor  # (n, nq) arm, hand and object joint positions
    qvel: torch.Tensor  # (n, nv)
    targets: torch.Tensor  # (n, nu) the smoothed actuator targets (moving-average state)
    actions: torch.Tensor  # (n, num_actions) the last action (observed by the policy)
    mount_offset: torch.Tensor  # (n, 3) the hand mount offset the state was captured with
    object_xy0: torch.Tensor  # (n, 2) the object's start xy of that episode (r_xy refers to it)
    stage: torch.Tensor  # (n,) int64, the capture stage: an index into :data:`STAGE_NAMES`

    def __len__(self) -> int:
        return int(self.qpos.shape[0])

    def to(self, device: torch.device | str) -> "StartStates":
        return StartStates(**{f.name: getattr(self, f.name).to(device) for f in fields(self)})


@dataclass(frozen=True)
class ObjectBanks:
    """One hand's banks over several objects in one: rows ``offset[j]`` to ``offset[j] + size[j]`` of ``states``
    are object ``j``'s, so a batch of worlds draws from its own objects' banks in one call (:meth:`sample`)."""

    states: StartStates
    offset: torch.Tensor  # (num_objects,) int64
    size: torch.Tensor  # (num_objects,) int64

    @classmethod
    def concat(cls, banks: Sequence[StartStates]) -> "ObjectBanks":
        """``banks[j]`` is object ``j``'s (all on one device)."""
        states = StartStates(**{f.name: torch.cat([getattr(b, f.name) for b in banks]) for f in fields(StartStates)})
        size = torch.tensor([len(b) for b in banks], device=states.qpos.device)
        return cls(states, torch.cumsum(size, 0) - size, size)

    def sample(self, objects: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
        """Rows of ``states``: for each entry of ``objects`` (object indices) a uniformly random one of its bank."""
        size = self.size[objects]
        u = torch.rand(len(objects), device=size.device, generator=gen)
        return self.offset[objects] + torch.minimum((u * size).long(), size - 1)


def start_states_path(obj: str, hand: str) -> Path:
    return cache_dir("start_states", obj) / f"{hand}.npz"


def bank_summary(obj: str, hand: str) -> dict[str, str | int]:
    """Which bank a result used: its path, number of states and a short sha256 of the file (for result files)."""
    path = start_states_path(obj, hand)
    with np.load(path, allow_pickle=False) as data:
        n = int(data["qpos"].shape[0])
    return {"path": str(path), "states": n, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()[:16]}


def bank_inputs(obj: str, hand: str) -> dict[str, str]:
    """Input -> sha256 of what a bank of ``hand`` on ``obj`` is captured from: the hand's inputs with its meshes
    (:func:`crossdex.inputs.hand_inputs`) and the object's mesh (``box``: the primitive)."""
    from crossdex.objects.catalog import mesh_sha256

    return hand_inputs(hand, meshes=True) | {f"object {obj}": "box" if obj == "box" else mesh_sha256(obj)}


def save_start_states(states: StartStates, path: Path, inputs: dict[str, str] | None = None) -> Path:
    """Write ``states`` to ``path`` atomically (plain arrays, no pickle), with ``inputs`` (:func:`bank_inputs`) and
    their fingerprint when given."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    arrays = {f.name: getattr(states, f.name).detach().cpu().numpy() for f in fields(states)}
    if inputs is not None:
        arrays |= {"inputs": np.array(json.dumps(inputs)), "inputs_sha256": np.array(inputs_fingerprint(inputs))}
    np.savez(tmp, **arrays)
    os.replace(tmp, path)
    return path


def load_start_states(obj: str, hand: str, nq: int, nv: int, nu: int, num_actions: int | None,
                      stages: tuple[str, ...] | None = None) -> StartStates:
    """The captured states of ``hand`` on ``obj`` (only those of ``stages``, :data:`STAGE_NAMES`, when given);
    clear errors when they are missing or do not fit the model (``num_actions=None``: actions of any width)."""
    path = start_states_path(obj, hand)
    hint = f"run `crossdex start-states --object {obj} --hands {hand}`"
    if not path.is_file():
        raise AssetError(f"no start states for {hand} on {obj} ({path}): {hint}")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {f.name: torch.as_tensor(data[f.name], dtype=torch.int64 if f.name == "stage" else torch.float32)
                      for f in fields(StartStates)}
            recorded = {k: str(data[k]) for k in ("inputs", "inputs_sha256") if k in data.files}
    except (OSError, ValueError, KeyError) as exc:
        raise AssetError(f"start states {path} are unreadable or older than their stage labels ({exc}): "
                         f"{hint}") from None
    if "inputs_sha256" in recorded:
        current = bank_inputs(obj, hand)
        if recorded["inputs_sha256"] != inputs_fingerprint(current):
            card = {"inputs": json.loads(recorded["inputs"])} if "inputs" in recorded else {}
            raise AssetError(f"start states {path} were captured before {', '.join(changed_inputs(card, current))} "
                             f"changed: {hint}")
    states = StartStates(**arrays)
    widths = {"qpos": nq, "qvel": nv, "targets": nu, "actions": num_actions, "mount_offset": 3, "object_xy0": 2}
    for name, width in widths.items():
        got = getattr(states, name)
        if got.ndim != 2 or (width is not None and got.shape[1] != width) or got.shape[0] != len(states):
            raise AssetError(f"start states {path}: {name} has shape {tuple(got.shape)}, the model needs "
                             f"({len(states)}, {width or 'any'}); {hint}")
    if states.stage.shape != (len(states),) or bool(((states.stage < 0) | (states.stage >= len(STAGE_NAMES))).any()):
        raise AssetError(f"start states {path}: stage labels must be {len(states)} indices into "
                         f"{list(STAGE_NAMES)}; {hint}")
    if stages is not None:
        keep = torch.isin(states.stage, torch.tensor([STAGE_NAMES.index(s) for s in check_stages(tuple(stages))]))
        if not bool(keep.any()):
            held = sorted({STAGE_NAMES[int(i)] for i in states.stage})
            raise AssetError(f"start states {path} hold no state of stages {list(stages)} (they hold {held}): "
                             f"{hint} --stages {','.join(stages)}")
        states = StartStates(**{f.name: getattr(states, f.name)[keep] for f in fields(StartStates)})
    if len(states) == 0:
        raise AssetError(f"start states {path} hold no state: {hint}")
    return states


#: capture stages, from the rest pose towards the grasp, in order (a bank's ``stage`` labels index this tuple):
#: "reach" (the arm a quarter into its approach, the palm about halfway between the rest pose and the object),
#: "approach" (open hand 13 cm over the object's centre of mass; side approach: behind it at grasp height),
#: "pregrasp" (open hand at grasp height) and "grasp" (hand closed around the object). Reach and approach states make
#: a reverse curriculum that covers the way from the rest pose to the grasp. Where in the script each is taken:
#: :data:`crossdex.grasps.capture.STAGES`.
STAGE_NAMES: tuple[str, ...] = ("reach", "approach", "pregrasp", "grasp")


def check_stages(stages: tuple[str, ...]) -> tuple[str, ...]:
    """``stages`` if it names one or more of :data:`STAGE_NAMES`, else a ValueError naming the valid ones."""
    if not stages or any(s not in STAGE_NAMES for s in stages):
        raise ValueError(f"stages {','.join(stages)!r}: choose from {', '.join(STAGE_NAMES)} (comma-separated)")
    return stages


def parse_stages(text: str) -> tuple[str, ...]:
    """``--stages``: comma-separated names of :data:`STAGE_NAMES`."""
    return check_stages(tuple(s.strip() for s in text.split(",") if s.strip()))


# What a diagnostic from captured states starts from unless told: the hand at the object, open or closed.
EVAL_STAGES = ("pregrasp", "grasp")


def start_stages_option(text: str | None, from_start_states: bool) -> tuple[str, ...] | None:
    """A tool's ``--start-stages`` (``text``) with its ``--from-start-states``: the stages (default
    :data:`EVAL_STAGES`), or None without ``--from-start-states``; a ValueError for bad names or stages without
    start states."""
    if not from_start_states:
        if text is not None:
            raise ValueError("--start-stages: only with --from-start-states")
        return None
    try:
        return parse_stages(text) if text is not None else EVAL_STAGES
    except ValueError as exc:
        raise ValueError(f"--start-stages: {exc}") from None
