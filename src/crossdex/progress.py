"""Progress lines of long phases (labelling, net training, evaluation): what is done, the time so far and the ETA
at the pace so far."""

from __future__ import annotations


def duration(seconds: float) -> str:
    """``42 s`` under a minute and a half, else ``7 min``."""
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min"


def progress_line(done: int, total: int, elapsed: float, unit: str) -> str:
    """``"8/16 episodes, 2 min, ETA 2 min"`` (ETA ``unknown`` until something is done)."""
    eta = duration(elapsed * (total - done) / done) if done else "unknown"
    return f"{done}/{total} {unit}, {duration(elapsed)}, ETA {eta}"
