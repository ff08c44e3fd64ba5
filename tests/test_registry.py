"""The hand registry: finger mappings, the fixed-width label and tip slots, isolated YAML errors, derived hands."""

from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import torch
import yaml
from synthetic_hand import THREE_FINGER, THREE_FINGER_SLOT, registry_with_three_finger_hand

from crossdex.errors import ConfigError, CrossDexError
from crossdex.hands import hand_names, load_hand, registry, resolve_hands
from crossdex.hands.derive import derive_hand
from crossdex.hands.slots import (FINGER_ORDER, LABEL_WIDTH, MAX_HAND_DOF, OBS_FINGERS, SHIPPED_LABEL_SLOTS,
                                  check_hand_dof, label_slots, obs_tip_indices, one_hot_labels)
from crossdex.retarget.frames import human_targets, human_tip_ids, measure_alignment
from crossdex.retarget.objectives import make_objective
from crossdex.rl.env_settings import check_label_width


@pytest.fixture
def hands_dir(tmp_path, monkeypatch):
    """A copy of the registry with the three-finger hand, in force for the test."""
    hands = registry_with_three_finger_hand(tmp_path)
    monkeypatch.setattr(registry, "HANDS_DIR", hands)
    return hands


def _write_hand(hands_dir, name: str, **changes) -> None:
    """``hands_dir/<name>.yaml``: the three-finger hand's YAML under another name, with ``changes``."""
    data = yaml.safe_load((hands_dir / f"{THREE_FINGER}.yaml").read_text())
    data.update(name=name, **changes)
    data = {k: v for k, v in data.items() if v is not None}
    (hands_dir / f"{name}.yaml").write_text(yaml.safe_dump(data))


@pytest.mark.parametrize("hand", hand_names())
def test_every_hand_maps_its_fingers_and_has_a_label_slot(hand):
    cfg = load_hand(hand)
    assert len(cfg.fingers) == len(cfg.fingertip_links) and cfg.fingers[0] == "thumb"
    assert 0 <= cfg.label_slot < LABEL_WIDTH
    if hand in SHIPPED_LABEL_SLOTS:  # the defaults keep the shipped hands (and their retarget nets) as they were
        assert cfg.fingers == FINGER_ORDER[:len(cfg.fingertip_links)]
        assert cfg.label_slot == SHIPPED_LABEL_SLOTS[hand]


def test_label_slots_of_the_registry_differ_and_the_shipped_ones_keep_the_old_name_order():
    slots = [load_hand(h).label_slot for h in hand_names()]
    assert label_slots(hand_names(), slots) == slots and len(set(slots)) == len(slots)
    assert list(SHIPPED_LABEL_SLOTS) == sorted(SHIPPED_LABEL_SLOTS)  # slot i = the i-th shipped hand by name
    assert list(SHIPPED_LABEL_SLOTS.values()) == list(range(len(SHIPPED_LABEL_SLOTS)))


def test_one_hot_labels_have_the_fixed_width_whatever_the_batch():
    labels = one_hot_labels([1, 6], torch.tensor([0, 0, 1]))
    assert labels.shape == (3, LABEL_WIDTH)
    assert labels.argmax(-1).tolist() == [1, 1, 6] and labels.sum(-1).tolist() == [1.0, 1.0, 1.0]
    with pytest.raises(ConfigError, match="hands a and b both declare label_slot 7; give one another slot"):
        label_slots(["a", "b"], [7, 7])


def test_the_raw_joint_block_is_as_wide_as_the_largest_shipped_hand_and_refuses_larger_ones():
    assert MAX_HAND_DOF == max(load_hand(h).num_dof for h in SHIPPED_LABEL_SLOTS)
    check_hand_dof("shadow", MAX_HAND_DOF, "obs_hand_dof")
    with pytest.raises(ConfigError, match="hand big has 23 joints; obs_hand_dof holds at most 22"):
        check_hand_dof("big", 23, "obs_hand_dof")


@pytest.mark.parametrize("fingers, expected", [
    (("thumb", "index", "middle", "ring", "little"), [0, 1, 2, 3]),  # the little finger is not observed
    (("thumb", "index", "middle", "ring"), [0, 1, 2, 3]),
    (("thumb", "index", "middle"), [0, 1, 2, 2]),  # the ring slot repeats the middle finger
    (("thumb", "index", "ring"), [0, 1, 1, 2]),  # middle: index and ring are as near; the one nearer the index
    (("thumb", "middle", "ring", "little"), [0, 1, 1, 2]),
])
def test_tip_slots_repeat_the_nearest_present_finger(fingers, expected):
    assert len(expected) == len(OBS_FINGERS)
    assert obs_tip_indices(fingers) == expected


def test_a_three_finger_hand_is_derived_and_registered(hands_dir):
    hand = load_hand(THREE_FINGER)
    allegro = load_hand("allegro")
    assert hand.fingers == ("thumb", "index", "middle") and hand.label_slot == THREE_FINGER_SLOT
    assert hand.fingertip_links == tuple(t for t, f in zip(allegro.fingertip_links, allegro.fingers) if f != "ring")
    ring = {"joint_8.0", "joint_9.0", "joint_10.0", "joint_11.0"}
    assert hand.actuated_joints == tuple(j for j in allegro.actuated_joints if j not in ring)
    for path in (hand.urdf_path, hand.hand_urdf_path):
        root = ET.parse(path).getroot()
        joints = {j.get("name") for j in root.iter("joint")}
        links = {link.get("name") for link in root.iter("link")}
        assert not joints & ring and "link_11.0_tip" not in links and set(hand.fingertip_links) <= links
    assert THREE_FINGER in resolve_hands("test") and THREE_FINGER not in resolve_hands("train")


def test_a_three_finger_hand_retargets_to_the_human_thumb_index_and_middle(hands_dir):
    from crossdex.human import forward_kinematics

    hand = load_hand(THREE_FINGER)
    assert human_tip_ids(hand.fingers) == human_tip_ids(3) == human_tip_ids(load_hand("allegro").fingers)[:3]
    keypoints = forward_kinematics(torch.zeros(2, 45, dtype=torch.float64))
    targets = human_targets(keypoints, hand)
    torch.testing.assert_close(targets, human_targets(keypoints, "allegro")[:, :3])
    measured = measure_alignment(hand)  # the frame of the hand it came from, measured on its three fingers
    assert measured["flex_agreement"] > 0.99 and len(measured["robot_length"]) == 3
    np.testing.assert_allclose(measured["finger_axis"], hand.retarget.finger_axis, atol=1e-6)
    np.testing.assert_allclose(measured["palm_normal"], hand.retarget.palm_normal, atol=1e-6)
    dexpilot = make_objective("dexpilot", 3)
    assert dexpilot.num_vectors == 3 + 3  # three tip pairs, three palm vectors
    with pytest.raises(ConfigError, match="retargeting needs 3 to 5 fingertips, got 2"):
        human_tip_ids(2)


def test_deriving_refuses_the_thumb_an_absent_finger_and_a_taken_name(hands_dir, tmp_path):
    with pytest.raises(ConfigError, match="--drop thumb: every hand keeps its thumb"):
        derive_hand("allegro", ["thumb"], "x", 7, robots=tmp_path / "r")
    with pytest.raises(ConfigError, match="--drop little: give fingers of allegro: index, middle, ring"):
        derive_hand("allegro", ["little"], "x", 7, robots=tmp_path / "r")
    with pytest.raises(ConfigError, match=f"hand '{THREE_FINGER}' exists already"):
        derive_hand("leap", ["ring"], THREE_FINGER, 7, robots=tmp_path / "r")


@pytest.mark.parametrize("changes, message", [
    ({"fingertip_links": ["link_15.0_tip", "link_3.0_tip"], "fingers": None},
     "fingertip_links needs 3 to 5 links (thumb first), got 2"),
    ({"fingers": ["thumb", "index", "pinky"]},
     "fingers entry 'pinky' is not one of thumb, index, middle, ring, little"),
    ({"fingers": ["index", "thumb", "middle"]}, "must start with thumb and name each finger once"),
    ({"fingers": ["thumb", "index"]}, "fingers names 2 fingers for 3 fingertip_links"),
    ({"label_slot": None}, "label_slot missing; give one of the free slots 6, 7, 8"),
    ({"label_slot": 3}, "label_slot 3 is leap's (slot 3); free slots: 6, 7"),
    ({"label_slot": 16}, "label_slot 16 is not an integer in 0..15"),
])
def test_a_bad_hand_yaml_is_one_line_naming_the_value(hands_dir, changes, message):
    _write_hand(hands_dir, "bad", **changes)
    with pytest.raises(ConfigError, match=re.escape(message)) as err:
        load_hand("bad")
    assert "\n" not in str(err.value) and f"{hands_dir / 'bad.yaml'}: " in str(err.value)  # the file it read


def test_a_malformed_hand_yaml_fails_only_the_commands_that_use_it(hands_dir, capsys):
    _write_hand(hands_dir, "broken", grip="firm")  # an unknown key
    (hands_dir / "garbled.yaml").write_text("name: [unclosed\n")  # not YAML at all
    assert load_hand("allegro").name == "allegro"
    assert resolve_hands("allegro,leap") == ["allegro", "leap"]
    assert "broken" in registry.test_hand_names()
    assert "garbled" not in registry.train_hand_names() + registry.test_hand_names()
    assert "warning: hand garbled skipped: config file" in capsys.readouterr().err
    with pytest.raises(ConfigError, match=re.escape(f"{hands_dir / 'broken.yaml'}: unknown key 'grip'; valid keys:")):
        resolve_hands("allegro,broken")
    with pytest.raises(ConfigError, match="garbled.yaml is not valid YAML"):
        load_hand("garbled")


def test_hand_listings_read_no_more_than_each_split(hands_dir):
    shutil.copy(hands_dir / f"{THREE_FINGER}.yaml", hands_dir / "extra.yaml")  # its name differs: only load_hand minds
    assert "extra" in registry.test_hand_names()
    with pytest.raises(ConfigError, match="name 'allegro3' differs from the file name 'extra'"):
        load_hand("extra")


def test_an_old_checkpoint_that_observed_the_registry_sized_label_is_one_line():
    with pytest.raises(CrossDexError, match=r"^checkpoint run/model_9.pt observes the hand label with one slot per "
                                            r"hand registered when it was trained; the label now has a fixed 16 "
                                            r"slots .* retrain it$"):
        check_label_width({"obs_embodiment_label": True}, "run/model_9.pt")
    check_label_width({"obs_embodiment_label": False}, "run/model_9.pt")  # no label: the width did not change
    check_label_width({"obs_embodiment_label": True, "label_width": LABEL_WIDTH}, "run/model_9.pt")
