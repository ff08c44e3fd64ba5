"""A scripted grasp through the env's own action path lifts a box with several hands.

The script (``crossdex.grasps.scripted``): palm facing down over the box, down to 5 cm over its centre, set back
along the finger axis so the box sits under the fingers' base, close (GRAB's first eigengrasp from its minimum to its
maximum, through the hand's retarget network or, on a fresh CI machine, the stand-in closure mapping), then up by
15 cm, below the success band. Each hand tries two set-backs.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest
import torch
from conftest import compiled_scene

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.grasps.contacts import object_contacts
from crossdex.grasps.scripted import (GraspScript, along, arm_waypoints, grasp_hand_actions, height_reference,
                                     object_extent, object_top, run_scripted_grasp, side_script, side_waypoints)
from crossdex.scene.config import load_scene_cfg
from crossdex.scene.objects import BOX_HALF_SIZE

HANDS = ["shadow", "allegro", "leap", "inspire"]
SET_BACKS = (0.04, 0.05)  # palm centre behind the box centre along the finger axis, one env each


def test_scripted_power_grasp_lifts_a_box_with_at_least_two_hands():
    env = GraspEnv(load_env_cfg(num_envs=len(SET_BACKS) * len(HANDS), hands=HANDS, objects=["box"], device="cpu",
                                allow_standin_retarget=True, reset_arm_noise=0.0, reset_object_xy_noise=0.0,
                                mount_noise_std=0.0, episode_length=600))
    last = sum(p[-1] for p in GraspScript().plan) - 1
    result = run_scripted_grasp(env, SET_BACKS, GraspScript(), contacts_at=(last,))
    assert all(e == -1 for r in result.values() for e in r["ended_at_step"]), f"an episode ended: {result}"
    heights = {h: r["final_com_z"] for h, r in result.items()}
    print(f"box centre heights after the scripted grasp (m, per set-back): {heights}")  # shown with pytest -s
    lifted = [h for h, zs in heights.items() if max(zs) > env.scene.table_top + BOX_HALF_SIZE + 0.1]
    assert len(lifted) >= 2, f"box centre heights after the scripted grasp: {heights}"
    # what holds a lifted box: hand bodies only, and their net force carries its weight
    for h in lifted:
        for z, c in zip(heights[h], result[h]["contacts"][str(last)]):
            if z > env.scene.table_top + BOX_HALF_SIZE + 0.1:
                assert "world" not in c["bodies"] and c["hand_bodies_touching"] >= 2, c
                assert c["net_force_n"][2] == pytest.approx(c["weight_n"], rel=0.15), c
                assert c["friction_available_n"] >= c["weight_n"], c


def test_a_box_at_rest_is_held_by_the_table_alone():
    env = GraspEnv(load_env_cfg(num_envs=2, hands=["allegro"], objects=["box"], device="cpu",
                                allow_standin_retarget=True))
    for _ in range(30):
        env.step(torch.zeros(env.num_envs, env.num_actions))
    c = object_contacts(env.groups[0], 1)
    assert list(c["bodies"]) == ["world"] and c["hand_bodies_touching"] == 0 and c["friction_available_n"] == 0
    assert c["net_force_n"] == pytest.approx([0.0, 0.0, c["weight_n"]], abs=1e-3 * c["weight_n"])
    assert c["weight_n"] == pytest.approx(float(env.groups[0].mjm.body_mass[env.groups[0].obj_body]) * 9.81)
    assert c["speed"] < 1e-3 and len(c["drive_force_use"]) == env.groups[0].hand.num_actuated
    assert c["drives_saturated"] == 0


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


def test_object_extent_is_the_box_face_along_any_axis():
    m, _ = compiled_scene("allegro", "box")
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    body = m.body("object").id
    centre = d.xipos[body]
    for axis in np.eye(3):
        for sign in (1.0, -1.0):
            assert object_extent(m, d, body, sign * axis) == pytest.approx(sign * centre @ axis + BOX_HALF_SIZE,
                                                                           abs=1e-6)


def test_along_a_polyline_gives_equal_shares_to_its_segments():
    points = torch.tensor([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    assert along(points, 0.0).tolist() == [0.0, 0.0] and along(points, 1.0).tolist() == [1.0, 2.0]
    assert along(points, 0.25).tolist() == [0.5, 0.0] and along(points, 0.75).tolist() == [1.0, 1.0]
    assert along(points[:1], 0.5).tolist() == [0.0, 0.0]


def test_side_approach_faces_the_object_from_the_arm_and_moves_in_small_steps():
    env = GraspEnv(load_env_cfg(num_envs=1, hands=["allegro"], objects=["box"], device="cpu",
                                allow_standin_retarget=True))
    script = replace(side_script(), above_com=(0.15, 0.04, 0.42))  # the box is low: grasp 4 cm over its centre
    path = side_waypoints(env, 0, 0.03, script)
    assert [len(leg) for leg in path] == [script.path_points] * 4  # over, behind, grasp, lifted
    g = env.groups[0]
    m, d = g.mjm, mujoco.MjData(g.mjm)
    mujoco.mj_forward(m, d)
    centre = d.xipos[g.obj_body].copy()
    d.qpos[g.arm_qadr.numpy()] = path[2][-1].numpy()  # at the grasp
    mujoco.mj_kinematics(m, d)
    rot = d.site_xmat[g.palm_site].reshape(3, 3)
    # the arm's base lies on -x of the object: the palm faces +x, the fingers point to -y (finger_side -1)
    assert rot @ np.asarray(g.hand.retarget.palm_normal) @ [1.0, 0.0, 0.0] > 0.97
    assert rot @ np.asarray(g.hand.retarget.finger_axis) @ [0.0, -1.0, 0.0] > 0.97
    palm = d.site_xpos[g.palm_site]
    expected = centre + [-(BOX_HALF_SIZE + script.standoff), 0.03, 0.04]  # behind the face, back along -fingers
    assert palm == pytest.approx(expected, abs=0.01)
    steps = [float((b - a).abs().max()) for leg in path[:3] for a, b in zip(leg[:-1], leg[1:])]
    assert max(steps) < 0.5, max(steps)  # a dense way in: no joint moves more than 0.5 rad between two points


def test_a_pinch_closes_with_the_point_between_thumb_and_index_tips_at_the_object():
    env = GraspEnv(load_env_cfg(num_envs=1, hands=["allegro"], objects=["box"], device="cpu",
                                allow_standin_retarget=True))
    g = env.groups[0]
    script = GraspScript(above_com=(0.13, 0.01, 0.2), hand_pose="pinch")
    grasp = arm_waypoints(env, 0, 0.0, script)[1][-1]  # arm joints at the closing waypoint
    q = env.hand_joint_targets(0, grasp_hand_actions(env, "pinch")["closed"][None])[0]
    m, d = g.mjm, mujoco.MjData(g.mjm)
    d.qpos[g.arm_qadr.numpy()], d.qpos[g.hand_qadr.numpy()] = grasp.numpy(), q.numpy()
    mujoco.mj_forward(m, d)
    between = d.site_xpos[g.all_tip_sites[:2].numpy()].mean(axis=0)
    assert between == pytest.approx(d.xipos[g.obj_body] + [0.0, 0.0, 0.01], abs=0.005)
    palm_normal = d.site_xmat[g.palm_site].reshape(3, 3) @ np.asarray(g.hand.retarget.palm_normal)
    assert palm_normal == pytest.approx([0.0, 0.0, -1.0], abs=0.02)  # from the top, the palm facing down
    with pytest.raises(ValueError, match="a pinch grasp comes from the top"):
        GraspScript(hand_pose="pinch", approach="side")


def test_the_grasp_commands_refuse_a_pinch_from_the_side_with_one_usage_line(capsys):
    from crossdex.cli import main

    for command in ("grasp-check", "start-states"):
        with pytest.raises(SystemExit) as exc:
            main([command, "--object", "box", "--hands", "allegro", "--hand-pose", "pinch", "--approach", "side"])
        assert exc.value.code == 2
        assert "a pinch grasp comes from the top, not approach 'side'" in capsys.readouterr().err


def test_a_hands_own_grasp_set_back_moves_its_power_grasp_back_along_the_fingers():
    from crossdex.hands import load_hand

    assert load_hand("svh").grasp_set_back == 0.04 and load_hand("shadow").grasp_set_back == 0.0
    env = GraspEnv(load_env_cfg(num_envs=1, hands=["svh"], objects=["box"], device="cpu",
                                allow_standin_retarget=True))
    g = env.groups[0]

    def palm_at_grasp(set_back: float) -> np.ndarray:
        d = mujoco.MjData(g.mjm)
        d.qpos[g.arm_qadr.numpy()] = arm_waypoints(env, 0, set_back, GraspScript())[1][-1].numpy()
        mujoco.mj_forward(g.mjm, d)
        return d.site_xpos[g.palm_site].copy()

    own = palm_at_grasp(0.0)
    g.hand = replace(g.hand, grasp_set_back=0.0)
    assert own == pytest.approx(palm_at_grasp(0.04), abs=1e-3)  # the hand's 4 cm, as if the env had asked for them
    assert np.linalg.norm(own - palm_at_grasp(0.0)) == pytest.approx(0.04, abs=2e-3)
    svh = load_hand("svh")  # only the top-down power grasp uses it (and a result file records what was used)
    assert GraspScript().hand_set_back(svh) == 0.04
    assert GraspScript(hand_pose="pinch").hand_set_back(svh) == 0.0 and side_script().hand_set_back(svh) == 0.0
