"""A scripted grasp through the env's own action path lifts a box with several hands.

The script (``crossdex.envs.scripted_grasp``): palm facing down over the box, down to 5 cm over its centre, set back
along the finger axis so the box sits under the fingers' base, close (GRAB's first eigengrasp from its minimum to its
maximum, through the hand's retarget network or, on a fresh CI machine, the stand-in closure mapping), then up by
15 cm, below the success band. Each hand tries two set-backs.
"""

from __future__ import annotations

import mujoco
import pytest
from conftest import compiled_scene

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.envs.scripted_grasp import GraspScript, height_reference, object_top, run_scripted_grasp
from crossdex.scene.config import load_scene_cfg
from crossdex.scene.objects import BOX_HALF_SIZE

HANDS = ["shadow", "allegro", "leap", "inspire"]
SET_BACKS = (0.04, 0.05)  # palm centre behind the box centre along the finger axis, one env each


def test_scripted_power_grasp_lifts_a_box_with_at_least_two_hands():
    env = GraspEnv(load_env_cfg(num_envs=len(SET_BACKS) * len(HANDS), hands=HANDS, objects=["box"], device="cpu",
                                allow_standin_retarget=True, reset_arm_noise=0.0, reset_object_xy_noise=0.0,
                                mount_noise_std=0.0, episode_length=600))
    result = run_scripted_grasp(env, SET_BACKS, GraspScript())
    assert all(e == -1 for r in result.values() for e in r["ended_at_step"]), f"an episode ended: {result}"
    heights = {h: r["final_com_z"] for h, r in result.items()}
    print(f"box centre heights after the scripted grasp (m, per set-back): {heights}")  # shown with pytest -s
    lifted = [h for h, zs in heights.items() if max(zs) > env.scene.table_top + BOX_HALF_SIZE + 0.1]
    assert len(lifted) >= 2, f"box centre heights after the scripted grasp: {heights}"


def test_grasp_heights_rise_only_for_an_object_taller_than_the_grasp_height():
    m, _ = compiled_scene("allegro", "box")
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    body = m.body("object").id
    top = load_scene_cfg().table_top + 2 * BOX_HALF_SIZE
    assert object_top(m, d, body) == pytest.approx(top, abs=1e-6)
    # the default grasp height (5 cm over the centre, 2 cm over the top) leaves the centre of mass as the reference
    assert height_reference(m, d, body, GraspScript()) == pytest.approx(d.xipos[body], abs=1e-9)
    # a palm at the centre would sit 3 cm inside the box: the reference rises to put it 5 mm below the top
    low = GraspScript(above_com=(0.13, 0.0, 0.2), below_top=0.005)
    raised = height_reference(m, d, body, low)
    assert raised[2] == pytest.approx(top - 0.005, abs=1e-6) and raised[:2] == pytest.approx(d.xipos[body][:2])
