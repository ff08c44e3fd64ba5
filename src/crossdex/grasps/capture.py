"""Start states captured from the scripted grasp (the banks the env reads: :mod:`crossdex.envs.start_states`).

:func:`capture_start_states` (``crossdex start-states``) runs :mod:`crossdex.grasps.scripted` with the env's reset
noise and keeps, per hand, the states at each capture stage (:data:`STAGES`) in which the fingertips and the palm
are near the object as the stage asks and it still rests on the table ("grasp": the end of the closing phase;
"pregrasp" adds the states before the closing, so the policy also practises closing the hand; "approach" and
"reach" add states on the arm's way there, a reverse curriculum from the grasp back towards the rest pose).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields, replace

import torch

from crossdex.envs import load_env_cfg
from crossdex.envs.grasp_env import GraspEnv
from crossdex.envs.start_states import (STAGE_NAMES, StartStates, bank_inputs, check_stages, save_start_states,
                                        start_states_path)
from crossdex.grasps.scripted import GraspScript, approach_script, scripted_actions
from crossdex.scene.config import SceneCfg


@dataclass(frozen=True)
class Stage:
    """Where in :class:`~crossdex.grasps.scripted.GraspScript`'s plan a start state is taken (the plan phase is
    the script's, ``GraspScript.stage_phases``), and what must hold there besides the object resting on the table."""

    index: int  # into GraspScript.stage_phases, in STAGE_NAMES order
    fraction: float  # of that phase's steps, at whose end the state is taken (1.0: the phase's last step)
    palm_near: bool  # the palm within the reward's "near" distance
    tips_near: bool  # the mean fingertip distance within the reward's "near" distance

    def step(self, script: GraspScript) -> int:
        """The control step (from the reset, 1-based) at which ``script`` reaches this stage."""
        phase = script.stage_phases[self.index]
        before = sum(steps for *_, steps in script.plan[:phase])
        return before + max(1, round(self.fraction * script.plan[phase][3]))


#: where in the script each capture stage (:data:`~crossdex.envs.start_states.STAGE_NAMES`, whose docs say what each
#: holds) is taken: reach a quarter into the approach phase, the others at the end of their phase
STAGES: dict[str, Stage] = dict(zip(STAGE_NAMES, (
    Stage(0, 0.25, palm_near=False, tips_near=False),  # reach
    Stage(1, 1.0, palm_near=False, tips_near=False),  # approach
    Stage(2, 1.0, palm_near=True, tips_near=False),  # pregrasp
    Stage(3, 1.0, palm_near=True, tips_near=True),  # grasp
), strict=True))



def capture_steps(script: GraspScript, stages: tuple[str, ...]) -> int:
    """The episode length a capture of ``stages`` needs: one control step more than ``script`` takes to reach the
    last of them (an episode ends at its last step, and the state after that step is already the next reset)."""
    return max(STAGES[name].step(script) for name in check_stages(stages)) + 1


def capture_grasp_states(env: GraspEnv, set_backs: tuple[float, ...], script: GraspScript,
                         rounds: int = 1, stages: tuple[str, ...] = ("grasp",)) -> list[StartStates]:
    """Per hand of ``env``, states of ``script`` at each of ``stages`` (:data:`STAGES`; default: the closed hand at
    the end of the closing phase) in which the stage's nearness conditions hold (the reward's "near" thresholds),
    the object is still within 2 cm of its rest height and no episode has ended. ``env`` needs ``len(set_backs)``
    envs per hand (the set-backs may repeat: each env has its own reset noise); ``rounds`` repeats the capture from
    fresh resets."""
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


def _keep_near_states(env: GraspEnv, alive: torch.Tensor, name: str, rest: float,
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


def capture_start_states(obj: str, hands: list[str], scene: SceneCfg, set_backs: tuple[float, ...] = (0.02, 0.04, 0.06),
                         copies: int = 8, rounds: int = 1, stages: tuple[str, ...] = ("grasp",),
                         approach: str = "top", hand_pose: str = "power", device: str = "cpu",
                         allow_standin_retarget: bool = False) -> dict[str, int]:
    """Capture ``obj``'s start states of each hand (``copies`` envs per set-back and hand, ``rounds`` times, with
    the env's reset noise) and save each hand's bank (``start_states_path``); returns the states kept per hand."""
    t0 = time.time()
    env_set_backs = set_backs * copies
    script = approach_script(approach, hand_pose)
    cfg = load_env_cfg(num_envs=len(env_set_backs) * len(hands), hands=hands, objects=[obj], device=device,
                       allow_standin_retarget=allow_standin_retarget)
    # the side script's stages come after the training episodes' 300 steps: a capture episode lasts long enough
    env = GraspEnv(replace(cfg, episode_length=max(cfg.episode_length, capture_steps(script, stages))), scene=scene)
    inputs = {hand: bank_inputs(obj, hand) for hand in hands}  # read before capturing: what it is made from
    states = capture_grasp_states(env, env_set_backs, script, rounds=rounds, stages=stages)
    kept = {}
    for hand, s in zip(hands, states):
        kept[hand] = len(s)
        tried = len(env_set_backs) * rounds * len(stages)
        if len(s):
            path = save_start_states(s, start_states_path(obj, hand), inputs[hand])
            print(f"{hand:>8}: kept {len(s)} of {tried} grasps -> {path}")
        else:
            print(f"{hand:>8}: kept none of {tried} grasps (nothing written)")
    print(f"{time.time() - t0:.0f} s")
    return kept
