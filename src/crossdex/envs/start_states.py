"""Episode start states captured from the scripted grasp: the hand closed around the object, not yet lifted (and,
optionally, the open hand at grasp height just before it closes).

An opt-in curriculum and a diagnostic (``start_state_fraction`` in cfg/env.yaml; not in the paper): a share of the
resets start from one of these states instead of the arm's rest pose, so PPO sees "hold and lift" without first
having to find a grasp. ``tools/capture_start_states.py`` runs :mod:`crossdex.envs.scripted_grasp` with the env's
reset noise and keeps, per hand, the states at the end of the closing phase in which the fingertips and the palm
are near the object and it still rests on the table ("grasp"; "pregrasp" adds the states before the closing, so the
policy also practises closing the hand; "approach" and "reach" add states on the arm's way there, a reverse
curriculum from the grasp back towards the rest pose). One ``.npz`` per hand and object under
``<cache>/start_states/<object>/<hand>.npz``, read without pickle. A bank records the fingerprint of what it was
captured from (:func:`bank_inputs`: the hand's YAML, URDFs and meshes, the object's mesh) and is refused once that
differs; a bank without one (captured before banks recorded it) is read as it is.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from crossdex.errors import AssetError
from crossdex.inputs import changed_inputs, hand_inputs, inputs_fingerprint
from crossdex.paths import cache_dir

if TYPE_CHECKING:  # the env imports this module
    from crossdex.envs.grasp_env import GraspEnv
    from crossdex.envs.scripted_grasp import GraspScript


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
    """The captured states of ``hand`` on ``obj`` (only those of ``stages``, :data:`STAGES`' names, when given);
    clear errors when they are missing or do not fit the model (``num_actions=None``: actions of any width)."""
    path = start_states_path(obj, hand)
    hint = f"run `python tools/capture_start_states.py --object {obj} --hands {hand}`"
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
    if states.stage.shape != (len(states),) or bool(((states.stage < 0) | (states.stage >= len(STAGES))).any()):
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


@dataclass(frozen=True)
class Stage:
    """Where in :class:`~crossdex.envs.scripted_grasp.GraspScript`'s plan a start state is taken (the plan phase is
    the script's, ``GraspScript.stage_phases``), and what must hold there besides the object resting on the table."""

    index: int  # into GraspScript.stage_phases, in STAGE_NAMES order
    fraction: float  # of that phase's steps, at whose end the state is taken (1.0: the phase's last step)
    palm_near: bool  # the palm within the reward's "near" distance
    tips_near: bool  # the mean fingertip distance within the reward's "near" distance

    def step(self, script: "GraspScript") -> int:
        """The control step (from the reset, 1-based) at which ``script`` reaches this stage."""
        phase = script.stage_phases[self.index]
        before = sum(steps for *_, steps in script.plan[:phase])
        return before + max(1, round(self.fraction * script.plan[phase][3]))


#: capture stages, from the rest pose towards the grasp: "reach" (the arm a quarter into its approach, the palm about
#: halfway between the rest pose and the object), "approach" (open hand 13 cm over the object's centre of mass; side
#: approach: behind it at grasp height), "pregrasp" (open hand at grasp height) and "grasp" (hand closed around the
#: object). Reach and approach states make a reverse curriculum that covers the way from the rest pose to the grasp.
STAGES: dict[str, Stage] = {
    "reach": Stage(0, 0.25, palm_near=False, tips_near=False),
    "approach": Stage(1, 1.0, palm_near=False, tips_near=False),
    "pregrasp": Stage(2, 1.0, palm_near=True, tips_near=False),
    "grasp": Stage(3, 1.0, palm_near=True, tips_near=True),
}
#: the stage names in order: a bank's ``stage`` labels index this tuple
STAGE_NAMES: tuple[str, ...] = tuple(STAGES)


def check_stages(stages: tuple[str, ...]) -> tuple[str, ...]:
    """``stages`` if it names one or more of :data:`STAGES`, else a ValueError naming the valid ones."""
    if not stages or any(s not in STAGES for s in stages):
        raise ValueError(f"stages {','.join(stages)!r}: choose from {', '.join(STAGES)} (comma-separated)")
    return stages


def parse_stages(text: str) -> tuple[str, ...]:
    """``--stages``: comma-separated names of :data:`STAGES`."""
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


def capture_steps(script: "GraspScript", stages: tuple[str, ...]) -> int:
    """The episode length a capture of ``stages`` needs: one control step more than ``script`` takes to reach the
    last of them (an episode ends at its last step, and the state after that step is already the next reset)."""
    return max(STAGES[name].step(script) for name in check_stages(stages)) + 1


def capture_grasp_states(env: "GraspEnv", set_backs: tuple[float, ...], script: "GraspScript",
                         rounds: int = 1, stages: tuple[str, ...] = ("grasp",)) -> list[StartStates]:
    """Per hand of ``env``, states of ``script`` at each of ``stages`` (:data:`STAGES`; default: the closed hand at
    the end of the closing phase) in which the stage's nearness conditions hold (the reward's "near" thresholds),
    the object is still within 2 cm of its rest height and no episode has ended. ``env`` needs ``len(set_backs)``
    envs per hand (the set-backs may repeat: each env has its own reset noise); ``rounds`` repeats the capture from
    fresh resets."""
    from crossdex.envs.scripted_grasp import scripted_actions

    ends: dict[int, list[str]] = {}
    for name in check_stages(stages):
        ends.setdefault(STAGES[name].step(script), []).append(name)
    if max(ends) >= env.max_episode_length:  # every episode would end first, and none of its states be kept
        raise ValueError(f"the script reaches stage {ends[max(ends)][0]!r} at control step {max(ends)}, not before "
                         f"the end of the env's {env.max_episode_length}-step episodes: give the env episodes of at "
                         f"least {max(ends) + 1} steps")
    rest = env.scene.table_top
    kept: list[list[dict[str, torch.Tensor]]] = [[] for _ in env.groups]
    for _ in range(rounds):
        env.reset(torch.arange(env.num_envs, device=env.device))
        alive = torch.ones(env.num_envs, dtype=torch.bool, device=env.device)
        actions = scripted_actions(env, set_backs, script)
        for step, action in zip(range(1, max(ends) + 1), actions):
            _, _, done, _ = env.step(action)
            alive &= ~done
            for name in ends.get(step, ()):
                _keep_near_states(env, alive, name, rest, kept)
    return [StartStates(**{f.name: torch.cat([r[f.name] for r in stage_kept]).detach().cpu().clone()
                           for f in fields(StartStates)}) for stage_kept in kept]


def _keep_near_states(env: "GraspEnv", alive: torch.Tensor, name: str, rest: float,
                      kept: list[list[dict[str, torch.Tensor]]]) -> None:
    stage, index = STAGES[name], STAGE_NAMES.index(name)
    s = env.state()
    good = alive & ((s["height"] - rest).abs() <= 0.02)
    if stage.palm_near:
        good &= s["palm_dist"] <= env.cfg.reward.palm_near
    if stage.tips_near:
        good &= s["tip_dist"] <= env.cfg.reward.tip_near
    for i, g in enumerate(env.groups):
        sl = env.slices[i]
        local = good[sl].nonzero().flatten()
        kept[i].append({"qpos": g.qpos[local], "qvel": g.qvel[local], "targets": env.targets[i][local],
                        "actions": env.actions[sl][local], "mount_offset": env.mount_offset[sl][local],
                        "object_xy0": env.object_xy0[sl][local],
                        "stage": torch.full((len(local),), index, dtype=torch.int64, device=local.device)})
