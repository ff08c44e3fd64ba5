"""The scripted-grasp table of ``make tables``: can each hand lift each object at all, under which scene?

``crossdex grasp-check`` results (``scripted_grasp`` kind), one row per object and script setup (approach, hand
pose, palm heights, set-backs, action noise, scene overrides), the newest file of each setup (an older one of the
same setup ran older code); per hand, how many of its episodes passed the env's success test.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from crossdex.reports.tables import DASH, Result, Table, group_by, paper_order

KIND = "scripted_grasp"
NOTE = ("`crossdex grasp-check`: IK waypoints for the arm, the hand closed through its retarget network, no reset "
        "noise unless the row says so, one episode per set-back (and per copy); a cell is the episodes that passed "
        "the env's success test over those run. The newest file of each setup; scene: the overrides of cfg/scene.yaml "
        "(\"default\": none; the defaults are those of the run's commit: friction rose from 1.0 to 2.0 on 2026-12-15, "
        "docs/training.md). A hand that fails here may still learn another grasp; one that succeeds shows the task "
        "is physically possible.")


def scripted_setup(r: Result) -> tuple[Any, ...]:
    """What tells two scripted-grasp runs apart (defaults for the fields older files lack)."""
    c = r.config
    return (str(r.metrics.get("object", c.get("object", "?"))), c.get("approach", "top"), c.get("hand_pose", "power"),
            json.dumps(c.get("above_com")), json.dumps(r.metrics.get("set_backs")), float(c.get("action_noise", 0.0)),
            c.get("noise_on", "all"), json.dumps(c.get("scene_overrides") or {}, sort_keys=True),
            json.dumps(_hand_set_backs(r), sort_keys=True))


def _hand_set_backs(r: Result) -> dict[str, float]:
    """The hands whose own ``grasp_set_back`` (cfg/hands/) moved their palm further back: a top-down power grasp's
    only (``GraspScript.hand_set_back``; files of 2026-12-22 before 11:00 UTC record it for every script, older ones
    lack it)."""
    if (r.config.get("approach", "top"), r.config.get("hand_pose", "power")) != ("top", "power"):
        return {}
    return {h: float(v) for h, v in (r.metrics.get("hand_grasp_set_back") or {}).items() if float(v)}


def _set_backs(r: Result) -> str:
    cell = ", ".join(f"{float(v):.2f}" for v in r.metrics.get("set_backs") or [])
    extra = ", ".join(f"{h} +{v:.2f}" for h, v in sorted(_hand_set_backs(r).items()))
    return f"{cell} ({extra})" if extra else cell


def _scene(overrides: dict[str, Any]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(overrides.items())) or "default"


def scripted_grasp_table(results: Sequence[Result]) -> tuple[Table, list[Result]]:
    """The table and the results it covers (every scripted-grasp result: the newest of a setup stands for it)."""
    scripted = [r for r in results if r.kind == KIND]
    hands = paper_order({h for r in scripted for h in r.metrics.get("per_hand", {})})
    t = Table("Scripted grasps: successes per hand", ["object", "grasp", "palm heights (m)", "set-backs (m)",
                                                      "noise", "scene", *hands, "file"], notes=[NOTE])
    newest = [max(rs, key=lambda r: r.date) for rs in group_by(scripted, scripted_setup).values()]
    for r in sorted(newest, key=lambda r: (scripted_setup(r)[0], r.date)):
        obj, approach, pose, *_ = scripted_setup(r)
        per_hand = r.metrics.get("per_hand", {})
        cells = []
        for h in hands:
            ok = per_hand.get(h, {}).get("succeeded")
            cells.append(f"{sum(map(bool, ok))}/{len(ok)}" if isinstance(ok, list) and ok else DASH)
        noise = float(r.config.get("action_noise", 0.0))
        above = r.config.get("above_com") or []
        t.rows.append([obj, f"{approach}, {pose}", " / ".join(f"{float(v):.2f}" for v in above),
                       _set_backs(r),
                       f"{noise:g} ({r.config.get('noise_on', 'all')})" if noise else "none",
                       _scene(r.config.get("scene_overrides") or {}), *cells, r.path.name])
    return t, scripted
