"""Eigengrasps (PCA fit, GRAB reference files, action scaling) and the GRAB hand-pose loader."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch

from crossdex.errors import ConfigError, UnknownNameError
from crossdex.human import (
    GRAB_KS,
    Eigengrasp,
    PoseShapeError,
    default_skeleton,
    fit_pca,
    forward_kinematics,
    load_grab_eigengrasp,
    load_grab_hand_poses,
)
from crossdex.human.pinch import pinch_coordinates, tip_distance
from crossdex.human.skeleton import FINGERS, MANO_KEYPOINT_NAMES

ID = {n: i for i, n in enumerate(MANO_KEYPOINT_NAMES)}


def correlated_poses(n: int = 500, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    latent = torch.randn(n, 6, generator=g, dtype=torch.float64)
    mix = torch.randn(6, 45, generator=g, dtype=torch.float64)
    return 0.3 * latent @ mix + 0.02 * torch.randn(n, 45, generator=g, dtype=torch.float64) + 0.1


def test_fit_pca_k45_round_trip_is_lossless():
    x = correlated_poses()
    eg = fit_pca(x, 45)
    assert eg.k == 45 and eg.mean.dtype == torch.float64
    torch.testing.assert_close(eg.eigen_vectors @ eg.eigen_vectors.T, torch.eye(45, dtype=torch.float64))
    torch.testing.assert_close(eg.reconstruct(eg.project(x)), x)


def test_fit_pca_orders_components_and_bounds_cover_data():
    x = correlated_poses()
    eg = fit_pca(x, 9)
    w = eg.project(x)
    var = w.var(0)
    assert torch.all(var[:-1] >= var[1:])  # descending explained variance
    assert torch.all(w >= eg.min_values - 1e-9) and torch.all(w <= eg.max_values + 1e-9)
    recon = eg.reconstruct(w)
    assert (recon - x).pow(2).mean() < 0.05 * (x - x.mean(0)).pow(2).mean()  # 6 latent dims: 9 suffice
    torch.testing.assert_close(eg.project(eg.reconstruct(w)), w)


def test_grab_files_load_and_k45_round_trip_is_lossless():
    for k in GRAB_KS:
        eg = load_grab_eigengrasp(k)
        assert eg.k == k and eg.eigen_vectors.dtype == torch.float32
    eg45 = load_grab_eigengrasp(45)
    torch.testing.assert_close(eg45.eigen_vectors, torch.eye(45))
    w = eg45.sample_uniform(64, generator=torch.Generator().manual_seed(0)).double()
    eg45 = eg45.to(dtype=torch.float64)
    theta = eg45.reconstruct(w)
    torch.testing.assert_close(eg45.project(theta), w)
    torch.testing.assert_close(eg45.reconstruct(eg45.project(theta)), theta)
    eg9, eg18 = load_grab_eigengrasp(9), load_grab_eigengrasp(18)
    torch.testing.assert_close(eg9.eigen_vectors, eg18.eigen_vectors[:9], atol=2e-4, rtol=0)
    torch.testing.assert_close(eg9.mean, eg45.mean.float())


def test_reconstruct_clips_and_scale_action_maps_to_bounds():
    eg = load_grab_eigengrasp(9)
    torch.testing.assert_close(eg.reconstruct(torch.zeros(9)), eg.mean)
    torch.testing.assert_close(eg.reconstruct(eg.max_values + 100), eg.reconstruct(eg.max_values))
    a = torch.stack([-torch.ones(9), torch.ones(9), torch.zeros(9)])
    w = eg.scale_action(a)
    torch.testing.assert_close(w[0], eg.min_values)
    torch.testing.assert_close(w[1], eg.max_values)
    torch.testing.assert_close(w[2], (eg.min_values + eg.max_values) / 2)
    assert eg.reconstruct(torch.zeros(7, 3, 9)).shape == (7, 3, 45)


def test_grab_mean_pose_is_a_relaxed_flexed_hand():
    skel = default_skeleton()
    kp = forward_kinematics(load_grab_eigengrasp(9).mean, skel).double().numpy()
    rest = skel.rest_keypoints
    for f in FINGERS:
        tip = kp[ID[f"{f}_tip"]]
        assert tip[1] < -0.03, f  # on the palm side (y < 0) of the flat hand's plane
        assert 0.03 < np.linalg.norm(tip - rest[ID[f"{f}_tip"]]) < 0.09, f  # measured 5.4-8.0 cm
        assert tip[0] < -0.09, f  # still reaching forward: not a fist
        if f != "thumb":  # every finger joint bends forward, none beyond 60 degrees (measured 9-45)
            p = kp[[ID[n] for n in ("wrist", f"{f}1", f"{f}2", f"{f}3", f"{f}_tip")]]
            b = np.diff(p, axis=0)
            b /= np.linalg.norm(b, axis=1, keepdims=True)
            bend = np.degrees(np.arccos(np.clip((b[:-1] * b[1:]).sum(1), -1, 1)))
            assert np.all((bend > 5) & (bend < 60)), (f, bend)


def test_k_and_shape_errors_are_clear():
    x = correlated_poses(50)
    for k in (0, 46, -3):
        with pytest.raises(ConfigError, match=rf"k={k} out of range; valid: integers 1\.\.45") as err:
            fit_pca(x, k)
        assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match=r"k=5 not available; valid: 1, 3, 9, 18, 36, 45"):
        load_grab_eigengrasp(5)
    with pytest.raises(PoseShapeError, match=r"\(50, 44\)"):
        fit_pca(x[:, :44], 3)
    eg = load_grab_eigengrasp(9)
    with pytest.raises(PoseShapeError, match=r"\(\.\.\., 9\); got \(8,\)"):
        eg.reconstruct(torch.zeros(8))
    with pytest.raises(PoseShapeError, match=r"\(\.\.\., 45\); got \(2, 44\)"):
        eg.project(torch.zeros(2, 44))
    with pytest.raises(PoseShapeError, match=r"eigengrasp arrays must have shapes"):
        Eigengrasp(torch.zeros(3, 44), torch.zeros(3), torch.zeros(3), torch.zeros(45), torch.ones(45))


def test_save_load_round_trip(tmp_path):
    eg = fit_pca(correlated_poses(100).float(), 3)
    eg.save(tmp_path / "eg.npz")
    back = Eigengrasp.load(tmp_path / "eg.npz")
    for name in ("eigen_vectors", "min_values", "max_values", "mean", "std"):
        torch.testing.assert_close(getattr(back, name), getattr(eg, name))
    with np.load(tmp_path / "eg.npz", allow_pickle=False) as d:
        assert sorted(d.files) == sorted(["eigen_vectors", "min_values", "max_values", "D_mean", "D_std"])


# --- GRAB loader -------------------------------------------------------------------------------


def test_load_grab_hand_poses_from_synthetic_sequences(tmp_path):
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(10, 45)).astype(np.float32), rng.normal(size=(6, 45)).astype(np.float32)
    (tmp_path / "s1").mkdir()
    seq = {  # the original GRAB layout: nested dicts saved as object arrays
        "rhand": {
            "params": {"fullpose": a, "global_orient": np.zeros((10, 3)), "transl": np.zeros((10, 3))},
            "vtemp": "tools/subject_meshes/male/s1_rhand.ply",
        },
        "lhand": {"params": {"fullpose": -a}},
        "framerate": 120.0,
        "gender": "male",
    }
    np.savez(tmp_path / "s1" / "apple_eat_1.npz", **seq)
    with48 = np.concatenate([np.zeros((6, 3)), b], 1)  # global orientation first
    np.savez(tmp_path / "s1" / "cup_lift.npz", rhand={"params": {"right_hand_pose": with48}})
    (tmp_path / "s2.pkl").write_bytes(pickle.dumps([b, a[:4]]))  # CrossDex's preprocessed list
    poses = load_grab_hand_poses(tmp_path)
    assert poses.dtype == torch.float32
    expect = np.concatenate([a, b, b, a[:4]])
    np.testing.assert_array_equal(poses.numpy(), expect)
    assert load_grab_hand_poses(tmp_path, stride=2).shape == (5 + 3 + 3 + 2, 45)
    assert fit_pca(poses, 9).k == 9


def test_grab_loader_refuses_code_in_npz(tmp_path):
    import os

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'pwned'}",))

    np.savez(tmp_path / "bad.npz", rhand=np.array([Evil()], dtype=object))
    from crossdex.human import UnsafePickleError

    with pytest.raises(UnsafePickleError, match="system"):
        load_grab_hand_poses(tmp_path)
    assert not (tmp_path / "pwned").exists()


def test_a_pinch_in_grabs_nine_eigengrasps_brings_thumb_and_index_tips_together():
    basis = load_grab_eigengrasp(9)
    w = pinch_coordinates(basis)
    assert w.shape == (9,) and (w >= basis.min_values).all() and (w <= basis.max_values).all()
    mean_gap, pinch_gap = float(tip_distance(basis, torch.zeros(9))), float(tip_distance(basis, w))
    assert mean_gap > 0.03 and pinch_gap < 0.012, (mean_gap, pinch_gap)  # 42 mm apart in the mean pose, 8 mm pinched
    assert torch.equal(pinch_coordinates(basis), w)  # deterministic for a seed
    # all 45 components reach what nine do, and more (the full pose space closes the gap)
    assert float(tip_distance(load_grab_eigengrasp(45), pinch_coordinates(load_grab_eigengrasp(45)))) < pinch_gap


def test_a_pinch_of_an_unknown_finger_is_refused_with_the_valid_names():
    with pytest.raises(UnknownNameError, match="unknown finger 'pinky'; valid: index, little, middle, ring, thumb"):
        pinch_coordinates(load_grab_eigengrasp(9), fingers=("thumb", "pinky"))
