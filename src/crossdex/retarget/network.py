"""Per-hand retargeting network: 45-d human finger pose -> all hand joints (CrossDex's ``RetargetingNN``).

``RetargetNet``: MLP 45 -> 512 -> 512 -> 512 -> n_dof (ReLU, 4 Linear layers), outputs every hand
joint in registry order (actuated, then coupled), like CrossDex which regresses all robot DoF. The
simulator drives the actuated joints (the coupled ones follow by their equality constraints);
:func:`fingertip_error_mm` therefore scores the actuated outputs with the couplings applied.
Trained with MSE and Adam (lr 1e-3, batch 256, 200 epochs), keeping the best validation epoch.

Files: ``cache_dir("retarget", hand)/net-k<k>-<objective>.pt`` (``state_dict``) and ``.json`` (card), written by
``crossdex retarget``; the repository ships nets in ``models/retarget/<hand>/`` (``--publish``). Every card
records the sha256 of the net's inputs (:func:`crossdex.retarget.inputs.net_inputs`: the hand's YAML, its URDFs,
the eigengrasp file, k and the objective); :func:`find_retarget_net` picks the file :func:`load_retarget_net`
reads: the locally built net, else the shipped one, and never one whose card records other (or no) inputs.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch
from torch import nn

from crossdex.errors import AssetError
from crossdex.hands import load_hand
from crossdex.human.skeleton import PoseShapeError
from crossdex.paths import cache_dir, repo_relative
from crossdex.progress import progress_line
from crossdex.retarget.dataset import RetargetData, check_k
from crossdex.retarget.inputs import changed_inputs, inputs_fingerprint, net_inputs
from crossdex.retarget.objectives import OBJECTIVES, make_objective
from crossdex.shipped import MODELS_DIR  # shipped nets: MODELS_DIR/retarget/<hand>/net-k<k>-<obj>.pt


class RetargetNet(nn.Module):
    """MLP ``(B, 45)`` human pose -> ``(B, n_out)`` hand joints."""

    def __init__(self, n_out: int, hidden: int = 512, n_in: int = 45):
        super().__init__()
        self.n_in, self.n_out, self.hidden = n_in, n_out, hidden
        self.net = nn.Sequential(
            nn.Linear(n_in, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, n_out),
        )

    def forward(self, pose45: torch.Tensor) -> torch.Tensor:
        if pose45.ndim != 2 or pose45.shape[-1] != self.n_in:
            raise PoseShapeError(f"RetargetNet input must have shape (B, {self.n_in}); got {tuple(pose45.shape)}")
        return self.net(pose45)




def net_paths(hand: str, k: int = 9, objective: str = "dexpilot") -> tuple[Path, Path]:
    """(weights, card) paths of a network built here: the build cache, where ``crossdex retarget`` writes."""
    d = cache_dir("retarget", hand)
    return d / f"net-k{k}-{objective}.pt", d / f"net-k{k}-{objective}.json"


def shipped_paths(hand: str, k: int = 9, objective: str = "dexpilot",
                  models_dir: Path | None = None) -> tuple[Path, Path]:
    """(weights, card) paths of the network shipped with the repository (``models/retarget/<hand>/``)."""
    d = (MODELS_DIR if models_dir is None else Path(models_dir)) / "retarget" / hand
    return d / f"net-k{k}-{objective}.pt", d / f"net-k{k}-{objective}.json"


@dataclass(frozen=True)
class NetChoice:
    """Which network file :func:`load_retarget_net` reads, and why (``weights`` None: no usable one)."""

    weights: Path | None
    source: str  # "cache" (built here), "shipped" (models/retarget) or "none"
    reason: str  # one line
    stale: tuple[str, ...] = ()  # inputs that changed since a skipped net was built


def _read_card(path: Path) -> dict | None:
    try:
        card = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return card if isinstance(card, dict) else None


def find_retarget_net(hand: str, k: int = 9, objective: str = "dexpilot") -> NetChoice:
    """The network of ``hand`` to use: the build cache's (a locally built one) unless its card records other inputs
    than the current ones (:func:`net_inputs`), else the shipped one if its card's ``inputs_sha256`` is the
    current inputs' fingerprint. A cache net whose card records no ``inputs_sha256`` is skipped too: nothing says
    what it was built from."""
    load_hand(hand)  # UnknownNameError for unknown hands
    current: dict[str, str] = {}

    def fingerprint() -> str:
        if not current:
            current.update(net_inputs(hand, k, objective))
        return inputs_fingerprint(current)

    notes, stale = [], []
    weights, card_path = net_paths(hand, k, objective)
    if weights.is_file():
        card = _read_card(card_path) or {}
        if card.get("inputs_sha256") == fingerprint():
            return NetChoice(weights, "cache", f"built here from the current inputs ({repo_relative(weights)})")
        if "inputs_sha256" in card:
            stale += changed_inputs(card, current)
            notes.append(f"{repo_relative(weights)} was built before {', '.join(stale)} changed")
        else:
            notes.append(f"{repo_relative(weights)} is skipped: its card records no inputs")
    else:
        notes.append(f"{repo_relative(weights)} not found")
    weights, card_path = shipped_paths(hand, k, objective)
    if not weights.is_file():
        notes.append(f"none shipped ({repo_relative(weights)})")
        return NetChoice(None, "none", "; ".join(notes), tuple(dict.fromkeys(stale)))
    card = _read_card(card_path)
    if card is None:
        notes.append(f"the shipped net's card {repo_relative(card_path)} is missing or unreadable")
    elif card.get("inputs_sha256") == fingerprint():
        return NetChoice(weights, "shipped", f"shipped, built from the current inputs ({repo_relative(weights)})")
    else:
        changed = changed_inputs(card, current)
        stale += changed
        notes.append(f"the shipped {repo_relative(weights)} is stale: its inputs changed ({', '.join(changed)})")
    return NetChoice(None, "none", "; ".join(notes), tuple(dict.fromkeys(stale)))


def rebuild_hint(hands: list[str], k: int = 9, objective: str = "dexpilot", publish: bool = False) -> str:
    """How to build the networks of ``hands`` (and, ``publish``, to ship them again), with a rough time."""
    names = ",".join(hands)
    opts = "" if (k, objective) == (9, "dexpilot") else f" --k {k} --objective {objective}"
    cli = f"crossdex retarget --hand {names}{opts}"
    total = f", {2 * len(hands)}-{3 * len(hands)} min in all" if len(hands) > 1 else ""
    hint = (f"build {'it' if len(hands) == 1 else 'them'} with `{f'make retarget HAND={names}' if not opts else cli}` "
            f"(50,000 labels per hand) or, in about 2-3 min per hand on 2 CPU cores{total}, "
            f"`{cli} --samples 10000 --workers 2`")
    return hint + (f", then ship {'it' if len(hands) == 1 else 'them'} with `{cli} --publish`" if publish else "")


def fingertip_error_mm(hand: str, q_pred: torch.Tensor, q_ref: torch.Tensor) -> torch.Tensor:
    """Per pose, the mean over fingers of the fingertip distance (mm) between two joint sets (N, n_dof).

    Only the actuated entries are used (couplings re-applied), as in simulation.
    """
    from crossdex.retarget.frames import palm_kinematics

    kin = palm_kinematics(hand)
    n = kin.num_actuated
    a = kin.points(q_pred[:, :n].to(torch.float64))
    b = kin.points(q_ref[:, :n].to(torch.float64))
    return (a - b).norm(dim=-1).mean(-1) * 1000.0


def split_indices(n: int, val_frac: float = 0.05, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """(validation, training) index tensors of a seeded random split."""
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(seed))
    n_val = max(1, int(round(val_frac * n)))
    if n - n_val < 1:
        raise ValueError(f"need at least 2 samples to train; got {n}")
    return perm[:n_val], perm[n_val:]


def train_retarget_net(data: RetargetData, epochs: int = 200, batch: int = 256, lr: float = 1e-3,
                       val_frac: float = 0.05, seed: int = 0, device: str | torch.device = "cpu",
                       log: Callable[[str], None] | None = None, val_index: torch.Tensor | None = None,
                       tip_error: bool = True) -> tuple[RetargetNet, dict]:
    """Train on ``data`` (held-out ``val_frac``, or the given ``val_index``); returns the best-validation
    net and its metrics. ``tip_error=False`` skips the fingertip error (it needs the robot URDFs)."""
    device = torch.device(device)
    g = torch.Generator().manual_seed(seed)
    n = data.pose45.shape[0]
    if val_index is None:
        vi, ti = split_indices(n, val_frac, seed)
    else:
        vi = val_index.long()
        mask = torch.ones(n, dtype=torch.bool)
        mask[vi] = False
        ti = mask.nonzero()[:, 0]
    x_tr, y_tr = data.pose45[ti].to(device), data.q[ti].to(device)
    x_va, y_va = data.pose45[vi].to(device), data.q[vi].to(device)
    torch.manual_seed(seed)
    net = RetargetNet(data.q.shape[1]).to(device)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    best, best_state, best_epoch = math.inf, None, -1
    t0 = time.perf_counter()
    for epoch in range(epochs):
        net.train()
        order = torch.randperm(x_tr.shape[0], generator=g).to(device)
        for s in range(0, x_tr.shape[0], batch):
            idx = order[s : s + batch]
            loss = nn.functional.mse_loss(net(x_tr[idx]), y_tr[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            val = nn.functional.mse_loss(net(x_va), y_va).item()
        if val < best:
            best, best_epoch = val, epoch
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        if log and (epoch % 20 == 0 or epoch == epochs - 1):
            log(f"{progress_line(epoch + 1, epochs, time.perf_counter() - t0, 'epochs')}: train {loss.item():.5f}  "
                f"val {val:.5f} rad^2")
    net.load_state_dict(best_state)
    net.eval()
    with torch.no_grad():
        pred = net(x_va).cpu()
    tip = fingertip_error_mm(data.hand, pred, y_va.cpu()) if tip_error else None
    metrics = {
        "val_mse_rad2": best,
        "best_epoch": best_epoch,
        "fingertip_err_mm": None if tip is None else float(tip.mean()),
        "fingertip_err_mm_p95": None if tip is None else float(tip.quantile(0.95)),
        "train_samples": int(ti.numel()),
        "val_samples": int(vi.numel()),
        "train_seconds": time.perf_counter() - t0,
    }
    return net.cpu(), metrics


def save_retarget_net(net: RetargetNet, card: dict, hand: str, k: int = 9,
                      objective: str = "dexpilot") -> tuple[Path, Path]:
    """Write the state dict and the JSON card (with ``inputs`` and ``inputs_sha256``, taken from ``card`` when it
    has them, else from the current inputs) to the build cache; returns their paths."""
    wpath, cpath = net_paths(hand, k, objective)
    torch.save(net.state_dict(), wpath)
    inputs = card.get("inputs") or net_inputs(hand, k, objective)  # what it was built from (the CLI reads it first)
    card = {**card, "hand": hand, "k": k, "objective": objective, "n_out": net.n_out, "hidden": net.hidden,
            "joints": list(load_hand(hand).joints), "weights": wpath.name,
            "inputs": inputs, "inputs_sha256": inputs_fingerprint(inputs)}
    cpath.write_text(json.dumps(card, indent=2) + "\n")
    return wpath, cpath


def load_retarget_net(hand: str, k: int = 9, objective: str = "dexpilot",
                      device: str | torch.device = "cpu") -> RetargetNet:
    """The trained network of ``hand`` in eval mode, from the file :func:`find_retarget_net` picks; no usable file
    (missing, or built from other inputs) or a corrupt one raises :class:`AssetError` saying how to rebuild it."""
    cfg = load_hand(hand)  # UnknownNameError for unknown hands
    check_k(k)
    if objective not in OBJECTIVES:
        make_objective(objective, 5)
    choice = find_retarget_net(hand, k, objective)
    hint = rebuild_hint([hand], k, objective, publish=bool(choice.stale))
    if choice.weights is None:
        raise AssetError(f"no usable retarget network for {hand} (k={k}, {objective}): {choice.reason}; {hint}")
    wpath = choice.weights
    try:
        state = torch.load(wpath, map_location="cpu", weights_only=True)
        net = RetargetNet(cfg.num_dof)
        net.load_state_dict(state)
    except Exception as exc:  # unpickling / shape errors
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise AssetError(f"retarget network {wpath} is corrupt or does not match hand {hand} "
                         f"({cfg.num_dof} joints): {msg}; {hint}") from exc
    return net.to(device).eval()
