"""Retarget networks shipped in models/retarget: the inputs fingerprint, the lookup order (built here, then shipped,
never a stale one), every missing hand in one error, ``--publish`` and the manifest (CPU, a few seconds)."""

from __future__ import annotations

import hashlib
import json
import shutil

import pytest
import torch
from conftest import command

from crossdex.envs.actions import require_retarget_nets
from crossdex.errors import AssetError, CrossDexError
from crossdex.hands import hand_names, load_hand, registry
from crossdex.hands.slots import SHIPPED_LABEL_SLOTS
from crossdex.paths import CFG_DIR, REPO_ROOT
from crossdex.retarget import dataset, network
from crossdex.retarget.network import RetargetNet, changed_inputs, find_retarget_net, inputs_fingerprint
from crossdex.retarget.network import load_retarget_net, net_inputs, net_paths, save_retarget_net, shipped_paths
from crossdex.retarget.publish import publish

retarget = command("retarget")

HAND = "inspire"  # the smallest net (12 joints)
YAML = f"cfg/hands/{HAND}.yaml"


@pytest.fixture
def store(tmp_path, monkeypatch):
    """An empty build cache and an empty models/ folder."""
    monkeypatch.setenv("CROSSDEX_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(network, "MODELS_DIR", tmp_path / "models")
    return tmp_path


def edit_hand_yaml(tmp_path, monkeypatch, hand: str = HAND) -> None:
    """Point the registry at a copy of cfg/hands whose ``hand`` YAML has one more comment line."""
    hands = tmp_path / "hands"
    shutil.copytree(CFG_DIR / "hands", hands)
    with open(hands / f"{hand}.yaml", "a") as f:
        f.write("# edited\n")
    monkeypatch.setattr(registry, "HANDS_DIR", hands)


def tiny_net(hand: str = HAND, seed: int = 0) -> RetargetNet:
    torch.manual_seed(seed)
    return RetargetNet(load_hand(hand).num_dof)


def test_fingerprint_follows_every_input(tmp_path, monkeypatch):
    inputs = net_inputs(HAND)
    assert list(inputs) == [YAML, load_hand(HAND).urdf, load_hand(HAND).hand_urdf, "eigengrasps/grab_pca_9.npz",
                            "k", "objective"]
    before = inputs_fingerprint(inputs)
    assert inputs_fingerprint(net_inputs(HAND)) == before  # deterministic
    assert set(changed_inputs({"inputs": inputs}, net_inputs(HAND, 3, "vector"))) == {
        "eigengrasps/grab_pca_3.npz", "eigengrasps/grab_pca_9.npz", "k", "objective"}
    assert inputs_fingerprint(net_inputs(HAND, 9, "vector")) != before
    edit_hand_yaml(tmp_path, monkeypatch)
    after = net_inputs(HAND)
    assert inputs_fingerprint(after) != before
    assert changed_inputs({"inputs": inputs}, after) == [YAML]
    assert changed_inputs({}, after) == list(after)  # a card without inputs: all of them may have changed
    assert (CFG_DIR / "hands" / f"{HAND}.yaml").read_text() != (tmp_path / "hands" / f"{HAND}.yaml").read_text()


def test_lookup_order_and_stale_shipped_net(store, monkeypatch):
    net = tiny_net()
    save_retarget_net(net, {"samples": 7, "fingertip_err_mm": 1.5}, HAND)
    card = json.loads(net_paths(HAND)[1].read_text())
    assert card["inputs_sha256"] == inputs_fingerprint(net_inputs(HAND))
    (store / "models").mkdir()
    (store / "models" / "manifest.json").write_text(json.dumps({"models": [{"file": "teacher.pt"}]}))
    [entry] = publish([HAND])
    manifest = json.loads((store / "models" / "manifest.json").read_text())
    assert manifest["models"] == [{"file": "teacher.pt"}]  # the teacher actors' key is kept
    assert manifest["retarget"] == [entry]
    weights, _ = shipped_paths(HAND)
    assert entry["file"] == f"retarget/{HAND}/net-k9-dexpilot.pt" and entry["samples"] == 7
    assert entry["sha256"] == hashlib.sha256(weights.read_bytes()).hexdigest()
    assert entry["inputs_sha256"] == card["inputs_sha256"] and entry["fingertip_err_mm"] == 1.5

    other = tiny_net(seed=1)  # a local build wins over the shipped net
    save_retarget_net(other, {}, HAND)
    assert find_retarget_net(HAND).source == "cache"
    x = torch.randn(4, 45)
    torch.testing.assert_close(load_retarget_net(HAND).net.state_dict()["0.weight"], other.net[0].weight)

    net_paths(HAND)[0].unlink()  # a fresh clone: the shipped net, matching the current inputs
    choice = find_retarget_net(HAND)
    assert (choice.source, choice.weights) == ("shipped", weights)
    with torch.no_grad():
        torch.testing.assert_close(load_retarget_net(HAND)(x), net(x))

    edit_hand_yaml(store, monkeypatch)  # now stale: treated as missing, the error names what changed
    choice = find_retarget_net(HAND)
    assert choice.weights is None and choice.stale == (YAML,)
    with pytest.raises(AssetError, match=rf"stale: its inputs changed \({YAML}\).*make retarget HAND={HAND}.*"
                                         r"--publish"):
        load_retarget_net(HAND)

    save_retarget_net(other, {}, HAND)  # rebuilt here from the edited YAML: used, the shipped one still stale
    assert find_retarget_net(HAND).source == "cache"


@pytest.mark.parametrize("recorded, note", [("other", "was built before"), ("none", "its card records no inputs")])
def test_a_cache_net_of_other_or_unknown_inputs_falls_back_to_the_shipped_one(store, recorded, note):
    save_retarget_net(tiny_net(), {}, HAND)
    publish([HAND])
    save_retarget_net(tiny_net(seed=1), {"inputs": {**net_inputs(HAND), YAML: "0" * 64}}, HAND)
    if recorded == "none":
        _, card_path = net_paths(HAND)
        card = json.loads(card_path.read_text())
        card_path.write_text(json.dumps({k: v for k, v in card.items() if not k.startswith("inputs")}))
    assert find_retarget_net(HAND).source == "shipped"
    shutil.rmtree(store / "models")
    choice = find_retarget_net(HAND)
    assert choice.weights is None and note in choice.reason
    assert choice.stale == ((YAML,) if recorded == "other" else ())


def test_labels_are_relabelled_after_an_input_changes(store, monkeypatch):
    calls = []
    label = dataset.label_poses
    monkeypatch.setattr(dataset, "label_poses", lambda *a, **kw: calls.append(1) or label(*a, **kw))
    first = dataset.build_dataset(HAND, samples=4)
    assert first.inputs_sha256 == inputs_fingerprint(net_inputs(HAND))
    assert dataset.build_dataset(HAND, samples=4).q.equal(first.q) and len(calls) == 1  # from the cache
    edit_hand_yaml(store, monkeypatch)
    again = dataset.build_dataset(HAND, samples=4)
    assert len(calls) == 2 and again.inputs_sha256 == inputs_fingerprint(net_inputs(HAND)) != first.inputs_sha256


def test_every_missing_hand_in_one_error(store):
    save_retarget_net(tiny_net("allegro"), {}, "allegro")
    hands = ["shadow", "allegro", "leap"]
    with pytest.raises(CrossDexError) as info:
        require_retarget_nets(hands, 9, "dexpilot")
    msg = str(info.value)
    assert "\n" not in msg
    assert "for 2 of 3 hands: shadow, leap;" in msg
    assert "`make retarget HAND=shadow,leap`" in msg
    assert "--hand shadow,leap --samples 10000 --workers 2" in msg and "4-6 min in all" in msg
    assert "allegro:" not in msg
    require_retarget_nets(hands, 9, "dexpilot", allow_standin=True)  # tests' stand-in: nothing to check
    require_retarget_nets(["allegro"], 9, "dexpilot")


def test_publish_refuses_a_stale_card(store, capsys):
    stale = {**net_inputs(HAND), YAML: "0" * 64}
    save_retarget_net(tiny_net(), {"inputs": stale}, HAND)
    assert retarget(["--publish", "--hand", HAND]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"error: cannot publish {HAND}:") and f"({YAML} changed)" in err
    assert not (store / "models").exists()  # nothing copied
    assert retarget(["--publish", "--hand", "shadow,allegro"]) == 2  # nothing built here
    assert "no network in the build cache" in capsys.readouterr().err

    _, card_path = net_paths(HAND)  # a card from before fingerprints: gets the current inputs' one
    card = json.loads(card_path.read_text())
    card_path.write_text(json.dumps({k: v for k, v in card.items() if not k.startswith("inputs")}))
    assert retarget(["--publish", "--hand", HAND, "--models-dir", str(store / "elsewhere")]) == 0
    shipped = json.loads((store / "elsewhere" / "retarget" / HAND / "net-k9-dexpilot.json").read_text())
    assert shipped["inputs_sha256"] == inputs_fingerprint(net_inputs(HAND))


def test_the_shipped_nets_match_the_manifest():
    """models/: k=9 DexPilot nets of registered hands (the six shipped ones at least), each file as the manifest
    says, each card with its inputs."""
    models = REPO_ROOT / "models"
    entries = {e["hand"]: e for e in json.loads((models / "manifest.json").read_text())["retarget"]
               if (e["k"], e["objective"]) == (9, "dexpilot")}
    assert set(SHIPPED_LABEL_SLOTS) <= set(entries) <= set(hand_names())
    for hand, e in entries.items():
        weights, card_path = shipped_paths(hand, models_dir=models)
        assert e["file"] == weights.relative_to(models).as_posix()
        assert (e["bytes"], e["sha256"]) == (weights.stat().st_size, hashlib.sha256(weights.read_bytes()).hexdigest())
        card = json.loads(card_path.read_text())
        assert card["inputs_sha256"] == e["inputs_sha256"] == inputs_fingerprint(card["inputs"])
        assert (card["samples"], card["fingertip_err_mm"]) == (e["samples"], e["fingertip_err_mm"])
