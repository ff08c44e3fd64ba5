"""Counts worlds whose MuJoCo Warp buffers ran full or whose solver hit its iteration limit, and keeps the peak
buffer usage per hand, so a run can show that ``nconmax`` / ``njmax`` (cfg/scene.yaml) are large enough."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from crossdex.envs.hand_group import HandGroup
from crossdex.sim.warp_sim import BUFFER_OVERFLOW, SOLVER_LIMIT


class BufferMonitor:
    def __init__(self, groups: Sequence[HandGroup]):
        self.groups = groups
        dev = groups[0].sim.torch_device
        self.peak_contacts = [torch.zeros((), dtype=torch.int32, device=dev) for _ in groups]
        self.peak_constraints = [torch.zeros((), dtype=torch.int32, device=dev) for _ in groups]

    def update(self) -> dict[str, torch.Tensor]:
        """After a physics step: the step-info terms (``Env/buffer_overflow``: worlds that dropped contacts or
        constraints; ``Env/solver_limit``: share of worlds whose solver stopped at its iteration limit)."""
        bits = []
        for i, g in enumerate(self.groups):
            usage = g.sim.buffer_usage()
            torch.maximum(self.peak_contacts[i], usage["contacts"].to(torch.int32), out=self.peak_contacts[i])
            torch.maximum(self.peak_constraints[i], usage["max_constraints"].to(torch.int32),
                          out=self.peak_constraints[i])
            bits.append(g.sim.take_overflow())
        overflow = torch.cat(bits)
        return {"Env/buffer_overflow": ((overflow & BUFFER_OVERFLOW) != 0).float().sum(),
                "Env/solver_limit": ((overflow & SOLVER_LIMIT) != 0).float().mean()}

    def report(self) -> dict[str, dict[str, float]]:
        """Per hand: the most contacts seen at once (per world on average, and as a share of ``naconmax``) and the
        most constraints in one world (and as a share of ``njmax``) since the env was built. MuJoCo Warp counts
        what it detects, kept or not, so a share above 1 means the buffer was too small."""
        out = {}
        for i, g in enumerate(self.groups):
            cap = g.sim.capacity
            contacts, constraints = int(self.peak_contacts[i]), int(self.peak_constraints[i])
            out[g.hand.name] = {"peak_contacts_per_world": round(contacts / g.num_envs, 2),
                                "peak_contacts_of_naconmax": round(contacts / cap["naconmax"], 4),
                                "peak_constraints_one_world": constraints,
                                "peak_constraints_of_njmax": round(constraints / cap["njmax"], 4)}
        return out
