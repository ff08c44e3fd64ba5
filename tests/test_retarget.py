"""Retargeting: frames, palm-frame kinematics, objectives, OSQP optimizer, network, errors (CPU)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from crossdex.errors import AssetError, ConfigError, CrossDexError, UnknownNameError
from crossdex.hands import hand_names, load_hand
from crossdex.human import forward_kinematics
from crossdex.human.skeleton import PoseShapeError
from crossdex.retarget import (
    DexPilotObjective,
    OptimizerCfg,
    RetargetNet,
    RetargetOptimizer,
    build_dataset,
    human_targets,
    human_to_robot_rotation,
    load_retarget_net,
    measure_alignment,
    palm_kinematics,
    rotation_from_axes,
    save_retarget_net,
    train_retarget_net,
)

HANDS = hand_names()


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _power_grasp() -> torch.Tensor:
    """Hand-made 45-d power grasp: every finger joint flexed 1 rad about +z, thumb 0.6 rad toward the palm."""
    p = torch.zeros(15, 3, dtype=torch.float64)
    p[:12, 2] = 1.0  # index, middle, little, ring (MANO order)
    p[12:, 1] = -0.6  # thumb
    return p.reshape(45)


# ------------------------------------------------------------------------------------------ frames


def test_rotation_from_axes_maps_human_axes():
    f, n = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    r = rotation_from_axes(f, n + 0.1 * f)  # not orthogonal: Gram-Schmidt
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r @ [-1.0, 0, 0], f, atol=1e-12)
    np.testing.assert_allclose(r @ [0, -1.0, 0], n, atol=1e-12)
    with pytest.raises(ConfigError):
        rotation_from_axes(f, 2 * f)


@pytest.mark.parametrize("hand", HANDS)
def test_palm_frame_kinematics_matches_pytorch_kinematics(hand):
    from crossdex.kinematics import HandKinematics

    kin = palm_kinematics(hand)
    hk = HandKinematics(hand, dtype=torch.float64)
    g = torch.Generator().manual_seed(0)
    q = kin.lower + torch.rand(16, kin.num_actuated, generator=g, dtype=torch.float64) * (kin.upper - kin.lower)
    ref = hk.palm_frame_keypoints(hk.expand(q))
    tips, jac = kin.points_and_jacobian(q)
    assert (tips - ref).abs().max() < 1e-6  # metres (pytorch-kinematics offsets are float32-rounded)
    eps = 1e-6
    eye = torch.eye(kin.num_actuated, dtype=torch.float64)
    fd = torch.stack([(kin.points(q + eps * eye[i]) - kin.points(q - eps * eye[i])) / (2 * eps)
                      for i in range(kin.num_actuated)], dim=-1)
    assert (jac - fd).abs().max() < 1e-6


@pytest.mark.parametrize("hand", HANDS)
def test_yaml_alignment_matches_measurement(hand):
    cfg = load_hand(hand).retarget
    m = measure_alignment(hand, samples=300)
    assert np.dot(m["finger_axis"], cfg.finger_axis) > 0.999
    assert np.dot(m["palm_normal"], cfg.palm_normal) > 0.999
    assert m["flex_agreement"] > 0.8  # the cross-product normal and the flexion side agree
    assert m["thumb_side"] > 0.5  # right hand: the thumb lies on finger_axis x palm_normal
    assert cfg.scale == pytest.approx(m["scale_ratio"], abs=0.01)


@pytest.mark.parametrize("hand", HANDS)
def test_human_targets_in_robot_frame(hand):
    """The flat human middle finger points along finger_axis; flexed tips move to the palm_normal side."""
    cfg = load_hand(hand)
    kp = forward_kinematics(torch.stack([torch.zeros(45, dtype=torch.float64), _power_grasp()]))
    t = human_targets(kp, cfg)
    f = np.asarray(cfg.retarget.finger_axis) / np.linalg.norm(cfg.retarget.finger_axis)
    mid = t[0, 2].numpy()
    assert mid @ f / np.linalg.norm(mid) > 0.999
    moved = (t[1, 1:] - t[0, 1:]).mean(0).numpy()
    assert moved @ np.asarray(cfg.retarget.palm_normal) > 0
    r = human_to_robot_rotation(cfg)
    assert np.linalg.det(r) == pytest.approx(1.0)


# ------------------------------------------------------------------------------------------ optimizer


@pytest.mark.parametrize("hand", HANDS)
def test_position_self_consistency(hand):
    """The robot's own fingertips (random joint configurations) are recovered within 2 mm (OSQP).

    Configurations are uniform in the central 80 % of every joint range: near the limits the
    least-squares problem has local minima (e.g. LEAP's thumb hyper-extended to 1 % of its limit)
    that none of the starts reaches.
    """
    opt = RetargetOptimizer(hand, "position", OptimizerCfg(solver="osqp", restarts=2, rest_weight=0.0), scale=1.0)
    kin = opt.kin
    g = torch.Generator().manual_seed(1)
    u = 0.1 + 0.8 * torch.rand(24, kin.num_actuated, generator=g, dtype=torch.float64)
    q = kin.lower + u * (kin.upper - kin.lower)
    targets = kin.points(q)
    res = opt.solve(targets)
    err = (kin.points(res.q) - targets).norm(dim=-1)
    assert err.max() < 2e-3, f"{hand}: worst fingertip error {err.max() * 1000:.2f} mm"
    assert res.stats["osqp_failures"] == 0
    assert ((res.q >= kin.lower - 1e-9) & (res.q <= kin.upper + 1e-9)).all()
    assert res.q_full.shape == (24, load_hand(hand).num_dof)


@pytest.mark.parametrize("hand", HANDS)
def test_dexpilot_power_grasp_flexes_every_finger(hand):
    """Each fingertip is closer to the palm centre for the power grasp than for the flat hand."""
    opt = RetargetOptimizer(hand, "dexpilot")
    res = opt.retarget(torch.stack([torch.zeros(45, dtype=torch.float64), _power_grasp()]))
    d = opt.kin.points(res.q).norm(dim=-1)  # (2, F) fingertip -> palm centre
    assert (d[1] < d[0] - 0.01).all(), f"{hand}: flat {d[0].tolist()} power {d[1].tolist()}"


def test_dexpilot_pinch_projection():
    """A human thumb-index pinch below 3 cm is projected: the robot's tips come much closer than the scaled human's."""
    obj = DexPilotObjective(5)
    assert obj.num_vectors == 15 and obj.n_pairs == 10
    hand = "shadow"
    opt = RetargetOptimizer(hand, "dexpilot")
    # Find the human pose: flex index and thumb until their tips are ~2 cm apart.
    p = torch.zeros(15, 3, dtype=torch.float64)
    p[0:3, 2] = torch.tensor([0.9, 0.9, 0.5])  # index
    best = None
    for a in torch.linspace(-1.2, 0.0, 25):
        for b in torch.linspace(0.0, 1.0, 11):
            pp = p.clone()
            pp[12:, 1] = a
            pp[13:, 2] = b
            kp = forward_kinematics(pp.reshape(45))
            dist = float((kp[16] - kp[17]).norm())
            if best is None or abs(dist - 0.02) < abs(best[0] - 0.02):
                best = (dist, pp.reshape(45))
    assert best[0] < 0.03
    res = opt.retarget(best[1][None])
    assert res.projected[0, 0]  # thumb-index pair
    tips = opt.kin.points(res.q)[0]
    robot = float((tips[0] - tips[1]).norm())
    assert robot < 0.6 * best[0] * opt.scale


def test_sequence_retargeting_is_smooth():
    opt = RetargetOptimizer("allegro", "dexpilot")
    t = torch.linspace(0, 1, 6, dtype=torch.float64)[:, None]
    poses = t * _power_grasp()[None]
    res = opt.retarget_sequence(poses)
    assert res.q.shape == (6, 16)
    d = opt.kin.points(res.q).norm(dim=-1).mean(-1)
    assert d[-1] < d[0] - 0.02


def test_pgn_fallback_runs():
    opt = RetargetOptimizer("inspire", "vector", OptimizerCfg(solver="pgn"))
    res = opt.retarget(torch.stack([torch.zeros(45, dtype=torch.float64), _power_grasp()]))
    assert torch.isfinite(res.q).all()


# ------------------------------------------------------------------------------------------ network


def test_tiny_network_learns(tmp_path, monkeypatch):
    """A few hundred labelled poses, a few epochs: held-out MSE well below the label variance."""
    monkeypatch.setenv("CROSSDEX_CACHE", str(tmp_path))
    data = build_dataset("inspire", k=9, objective="dexpilot", samples=400, seed=3)
    assert data.q.shape == (400, load_hand("inspire").num_dof)
    assert (tmp_path / "retarget" / "inspire" / "data-k9-dexpilot-n400-s3.pt").is_file()
    net, metrics = train_retarget_net(data, epochs=25, batch=64, val_frac=0.2, seed=0)
    n_val = metrics["val_samples"]
    variance = float(data.q.var(0).mean())  # MSE of predicting the mean
    # Measured: val MSE ~0.06 rad^2 (label variance ~0.24) and ~17 mm fingertip error after 20 epochs.
    assert n_val == 80
    assert metrics["val_mse_rad2"] < 0.5 * variance
    assert metrics["fingertip_err_mm"] < 30.0
    # Save / load round trip through the cache.
    save_retarget_net(net, {"samples": 400}, "inspire", 9, "dexpilot")
    loaded = load_retarget_net("inspire", 9, "dexpilot")
    x = data.pose45[:5]
    torch.testing.assert_close(loaded(x), net(x))
    assert build_dataset("inspire", k=9, objective="dexpilot", samples=400, seed=3).q.equal(data.q)  # cached


def test_load_errors(tmp_path, monkeypatch):
    from crossdex.retarget import network

    monkeypatch.setenv("CROSSDEX_CACHE", str(tmp_path))
    monkeypatch.setattr(network, "MODELS_DIR", tmp_path / "models")  # no shipped nets either
    with pytest.raises(AssetError, match="net-k9-dexpilot.pt"):
        load_retarget_net("shadow")
    bad, _ = save_retarget_net(RetargetNet(load_hand("shadow").num_dof), {}, "shadow")  # a card of current inputs
    bad.write_bytes(b"not a torch file")
    with pytest.raises(AssetError, match="corrupt"):
        load_retarget_net("shadow")
    torch.save(RetargetNet(3).state_dict(), bad)  # wrong output size
    with pytest.raises(AssetError, match="does not match"):
        load_retarget_net("shadow")
    with pytest.raises(UnknownNameError, match="unknown hand"):
        load_retarget_net("nohand")
    with pytest.raises(ConfigError, match="k=7"):
        load_retarget_net("shadow", k=7)
    with pytest.raises(UnknownNameError, match="objective"):
        load_retarget_net("shadow", objective="magic")


# ------------------------------------------------------------------------------------------ errors


def test_input_errors():
    opt = RetargetOptimizer("leap", "vector")
    with pytest.raises(PoseShapeError, match=r"\(B, 45\)"):
        opt.retarget(torch.zeros(3, 44))
    with pytest.raises(PoseShapeError, match=r"\(B, 4, 3\)"):
        opt.solve(torch.zeros(2, 5, 3))
    with pytest.raises(PoseShapeError, match="q_init"):
        opt.solve(torch.zeros(2, 4, 3), q_init=torch.zeros(2, 3))
    with pytest.raises(PoseShapeError):
        RetargetNet(16)(torch.zeros(2, 9))
    with pytest.raises(UnknownNameError, match="valid: dexpilot, position, vector"):
        RetargetOptimizer("leap", "dexpilots")
    with pytest.raises(UnknownNameError, match="unknown hand"):
        RetargetOptimizer("robotiq")
    with pytest.raises(UnknownNameError, match="QP solver"):
        OptimizerCfg(solver="cvxopt")
    with pytest.raises(ConfigError, match="k=4"):
        build_dataset("leap", k=4, samples=10)
    for exc in (PoseShapeError, UnknownNameError, ConfigError, AssetError):
        assert issubclass(exc, CrossDexError)


def test_cli_errors(capsys):
    from conftest import command

    main = command("retarget")
    assert main(["--hand", "nohand"]) == 2
    assert main(["--hand", "shadow", "--k", "2"]) == 2
    assert main(["--hand", "shadow", "--objective", "x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("error: ") for line in err)
