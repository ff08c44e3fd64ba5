"""Paper-shaped tables from the result JSONs (``make tables``; the page: :mod:`crossdex.reports.page`).

Tables: main results (state teachers per method and object, vision students), finetuning on an unseen hand, and the
retargeting-objective, eigengrasp-count and randomization ablations; the scripted grasps
(:mod:`crossdex.reports.scripted_table`); then the result kinds not tabulated. A row pools the results of one setup
(method + ablation knobs, :mod:`crossdex.rl.baselines`) and one training recipe (the run's non-paper training aids,
:func:`training_aids`; "paper" for none): within a run (one ``run_id``, else one checkpoint folder) the newest value per
hand, then the mean over runs (seeds) and, where a row spans several objects, over objects. Each row names its protocol;
"not run" marks a missing result. Paper numbers: ``cfg/paper_results.yaml``.
"""

from __future__ import annotations

import functools
import json
import math
import os
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from crossdex.config import read_yaml
from crossdex.envs.config import OWN_START
from crossdex.hands import test_hand_names, train_hand_names
from crossdex.objects.catalog import OBJECT_SETS
from crossdex.paths import CFG_DIR
from crossdex.rl.baselines import ablation_choices, ablation_values, infer_method, method_names, method_overrides, \
    variant_keys
from crossdex.scene.config import RUN_SCENE_KEYS

NOT_RUN = "not run"
DASH = "—"
TABULATED = ("teacher_eval", "student_eval", "finetune_eval")
CONFIG_ALIASES = {"k": "num_eigengrasps", "objective": "retarget_objective"}
FINETUNE_METHODS = ("crossdex", "no_pretrain", "mt_raw_a")
PAPER = "paper (Yuan et al. 2025)"
PAPER_RECIPE = "paper"  # a run with none of the non-paper training aids
UNRECORDED_RECIPE = "not recorded"  # an evaluation of a run whose training result is not in the folder
COMPARED_NOTE = ("Each knob value is compared with the default under one training recipe; \"main table\": the "
                 "default ran only under recipes no other row of this table used.")
HAND_ORDER = ("shadow", "allegro", "svh", "ability", "leap", "inspire")


@dataclass(frozen=True, eq=False)
class Result:
    """One result file (fields in ../shared/docs/results.md)."""

    path: Path
    kind: str
    date: str
    device: str
    metrics: dict[str, Any]
    config: dict[str, Any]
    folder_run_id: str | None = None  # the run id other results from the same checkpoint folder carry

    @property
    def run_id(self) -> str | None:
        """The ``run_id`` the result's checkpoint carries (None for results written before run ids)."""
        run_id = self.metrics.get("run_id")
        return run_id if isinstance(run_id, str) and run_id else None

    @property
    def checkpoint_folder(self) -> str | None:
        ckpt = self.metrics.get("checkpoint") or self.config.get("ckpt")
        return str(Path(ckpt).parent) if ckpt else None

    @property
    def settings(self) -> dict[str, Any]:
        """The env keys that tell setups apart, as recorded (``k``/``objective`` aliases resolved)."""
        keys = variant_keys()
        return {CONFIG_ALIASES.get(k, k): v for k, v in self.config.items() if CONFIG_ALIASES.get(k, k) in keys}

    @property
    def method(self) -> str:
        named = self.metrics.get("method") if self.kind == "finetune_eval" else self.config.get("method")
        if isinstance(named, str) and named:
            return named
        return infer_method(self.settings) or "custom"

    @property
    def ablations(self) -> dict[str, str]:
        return ablation_values(self.settings)

    @property
    def objects(self) -> tuple[str, ...]:
        objs = self.metrics.get("objects") or self.metrics.get("object") or self.config.get("objects") or ()
        return (objs,) if isinstance(objs, str) else tuple(objs)

    @property
    def run(self) -> str:
        """The run a result belongs to: the ``run_id`` its checkpoint carries (the same across resumes and machines),
        else the one results of its checkpoint's folder carry (:func:`adopt_run_ids`), else that folder, else the
        file itself."""
        return self.run_id or self.folder_run_id or self.checkpoint_folder or str(self.path)

    def under_rule(self, rule: str, start: str | None = None) -> "Result | None":
        """This result as scored by success rule ``rule``: itself if that is its rule, a copy with the success and falls
        of ``metrics.by_success_rule[rule]`` if it scored that rule too, else None. ``start``: as scored from that
        start distribution (``metrics.by_start[start]``, or the result itself where that is its ``metrics.start``);
        None: from the result's own headline start."""
        if start is not None and start != self.metrics.get("start", OWN_START):
            scored = ((self.metrics.get("by_start") or {}).get(start) or {}).get(rule)
            if not isinstance(scored, dict):
                return None
            return replace(self, metrics={**self.metrics, **scored, "success_rule": rule, "start": start})
        if self.metrics.get("success_rule", "consecutive") == rule:
            return self
        scored = (self.metrics.get("by_success_rule") or {}).get(rule)
        if not isinstance(scored, dict):
            return None
        return replace(self, metrics={**self.metrics, **scored, "success_rule": rule})

    @property
    def success(self) -> dict[str, float]:
        """Hand -> success rate (a bare number belongs to ``metrics.hand``); non-finite values are dropped."""
        raw = self.metrics.get("success")
        if isinstance(raw, (int, float)) and not isinstance(raw, bool):
            raw = {self.metrics.get("hand", "?"): raw}
        if not isinstance(raw, dict):
            return {}
        return {h: float(v) for h, v in raw.items()
                if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)}


def load_results(folders: Path | Sequence[Path]) -> tuple[list[Result], dict[str, str]]:
    """Every ``*.json`` under ``folders`` (one or several, recursively); unreadable ones come back as
    ``{name: reason}``."""
    results, skipped = [], {}
    folders = [folders] if isinstance(folders, (str, os.PathLike)) else folders
    for path in sorted(p for folder in folders for p in Path(folder).rglob("*.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            skipped[path.name] = f"not valid JSON ({str(exc).splitlines()[0][:80]})"
            continue
        if not isinstance(data, dict) or not isinstance(data.get("kind"), str):
            skipped[path.name] = "no 'kind' field"
            continue
        metrics, config = data.get("metrics"), data.get("config")
        results.append(Result(path, data["kind"], str(data.get("date", "")), str(data.get("device", "?")),
                              metrics if isinstance(metrics, dict) else {}, config if isinstance(config, dict) else {}))
    adopt_run_ids(results)
    return results, skipped


def adopt_run_ids(results: list[Result]) -> None:
    """Give results written before run ids (no ``metrics.run_id``) the id that results of the same checkpoint
    folder and training recipe carry, so a run resumed after run ids came counts as one run with its older
    checkpoints (in place). A folder whose results of that recipe carry several ids is ambiguous: none adopted."""
    ids: dict[tuple[str, str | None], set[str]] = defaultdict(set)
    for r in results:
        if r.run_id and r.checkpoint_folder:
            ids[(r.checkpoint_folder, training_aids(r))].add(r.run_id)
    for i, r in enumerate(results):
        if r.run_id or not r.checkpoint_folder:
            continue
        found = ids.get((r.checkpoint_folder, training_aids(r)), set())
        if len(found) == 1:
            results[i] = replace(r, folder_run_id=next(iter(found)))


# ------------------------------------------------------------------------------------------------ pooling


@dataclass
class Pooled:
    """Success per hand of a group of results, and the results that supplied the values."""

    success: dict[str, float]
    results: list[Result]
    partial: frozenset[str] = frozenset()  # hands some of the pooled runs or objects lack


def _mean(values: Iterable[float]) -> float:
    values = list(values)
    return sum(values) / len(values)


def _precedence(r: Result) -> tuple[float, int, str]:
    """Which of a run's results counts for a hand: the one that sorts last. A result that does not record its
    iterations (older evaluations) scored the run's final checkpoint."""
    iterations = r.metrics.get("iterations")
    return (math.inf if iterations is None else int(iterations)), int(r.metrics.get("episodes_per_hand") or 0), r.date


def pool_runs(results: Iterable[Result]) -> Pooled:
    """Per run the value of each hand from its latest checkpoint (most iterations), scored with the most episodes,
    the newest of those; then the mean over runs. A later, smaller re-evaluation (a check on the CPU) does not
    replace a fuller one of the same checkpoint."""
    by_run: dict[str, list[Result]] = defaultdict(list)
    for r in results:
        by_run[r.run].append(r)
    per_run, used = [], {}
    for run in by_run.values():
        latest: dict[str, tuple[float, Result]] = {}
        for r in sorted(run, key=_precedence):
            latest.update({h: (v, r) for h, v in r.success.items()})
        per_run.append({h: v for h, (v, _) in latest.items()})
        used.update({id(r): r for _, r in latest.values()})
    hands = {h for run in per_run for h in run}
    return Pooled({h: _mean(run[h] for run in per_run if h in run) for h in hands}, list(used.values()),
                  frozenset(h for h in hands if any(h not in run for run in per_run)))


def mean_over(pools: Sequence[Pooled]) -> Pooled:
    """Mean per hand over groups (e.g. objects), each hand over the groups that have it."""
    hands = {h for p in pools for h in p.success}
    partial = {h for h in hands if any(h not in p.success or h in p.partial for p in pools)}
    return Pooled({h: _mean(p.success[h] for p in pools if h in p.success) for h in hands},
                  [r for p in pools for r in p.results], frozenset(partial))


def group_by(results: Iterable[Result], key: Callable[[Result], Any]) -> dict[Any, list[Result]]:
    out: dict[Any, list[Result]] = defaultdict(list)
    for r in results:
        out[key(r)].append(r)
    return dict(out)


# ------------------------------------------------------------------------------------------------ cells


def fmt(value: float | None) -> str:
    return NOT_RUN if value is None else f"{value:.3f}"


def hand_cell(pooled: Pooled, hand: str) -> str:
    """One hand's value; ``*`` when some runs or objects of the row lack it."""
    return fmt(pooled.success.get(hand)) + ("*" if hand in pooled.partial and hand in pooled.success else "")


def hand_mean(pooled: Pooled, hands: Sequence[str]) -> str:
    """Mean over ``hands``; ``*`` when some of them were not evaluated (everywhere in the row)."""
    values = [pooled.success[h] for h in hands if h in pooled.success]
    if not values:
        return NOT_RUN
    partial = len(values) < len(hands) or any(h in pooled.partial for h in hands if h in pooled.success)
    return fmt(_mean(values)) + ("*" if partial else "")


def describe_objects(objects: Iterable[str]) -> str:
    objs = sorted(set(objects))
    return ", ".join(objs) if len(objs) <= 3 else f"{len(objs)} objects"


def _values(results: Sequence[Result], get: Callable[[Result], Any]) -> str:
    found = sorted({str(v) for r in results if (v := get(r)) is not None}, key=lambda s: (len(s), s))
    return "/".join(found)


def protocol(results: Sequence[Result]) -> str:
    """objects · seeds · envs · iterations · eval episodes per hand · device, of the results in a cell."""
    if not results:
        return DASH
    trained = [r for r in results if "iters" in r.config]  # evaluation-only results carry an eval seed
    parts = [describe_objects(o for r in results for o in r.objects) or "?"]
    for label, get in (("seed", lambda r: r.config.get("seed")), ("envs", lambda r: r.config.get("envs")),
                       ("it", lambda r: r.metrics.get("iterations")),
                       ("ep/hand", lambda r: r.metrics.get("episodes_per_hand"))):
        text = _values(trained if label == "seed" else results, get)
        if text:
            parts.append(f"seed {text}" if label == "seed" else f"{text} {label}")
    parts.append(_values(results, lambda r: r.device))
    return " · ".join(parts)


# env overrides that training_aids names in its own words; every other env override is listed as "key value"
_ENV_AIDS_NAMED = frozenset({"start_state_fraction", "start_state_stages", "arm_action", "success_rule", "reward"})


def run_recipes(results: Iterable[Result]) -> dict[str, str]:
    """Run -> its training recipe: the training aids of the run's newest training result (``PAPER_RECIPE``: none).

    Evaluation-only results (``make eval``) carry no training settings and take their run's recipe from here."""
    recipes = {}
    for r in sorted((r for r in results if "iters" in r.config), key=lambda r: r.date):
        if r.kind == "finetune_eval" and "env_overrides" not in r.config:
            continue  # written before finetuning recorded its recipe (the pretrained run's plus its own --env)
        recipes[r.run] = training_aids(r) or PAPER_RECIPE
    return recipes


def run_training_devices(results: Iterable[Result]) -> dict[str, str]:
    """Run -> where it trained, "CPU" or "GPU" ("CPU+GPU" for a run resumed across them), from its training results.

    The main tables keep runs trained at CPU scale out of the rows of GPU-trained runs of the same recipe."""
    where: dict[str, set[str]] = defaultdict(set)
    for r in results:
        if "iters" in r.config:
            where[r.run].add("CPU" if r.device == "cpu" else "GPU")
    return {run: "+".join(sorted(devices)) for run, devices in where.items()}


@functools.cache
def _policy_env_defaults() -> dict[str, Any]:
    """cfg/env.yaml's settings less the run's own keys (read once per process)."""
    from crossdex.envs.config import load_env_cfg
    from crossdex.rl.env_settings import RUN_ENV_KEYS, plain_settings

    return {k: v for k, v in plain_settings(load_env_cfg()).items() if k not in RUN_ENV_KEYS}


def changed_env_settings(config: dict) -> dict:
    """The env settings a result records in full (a student's: its teachers' env) that differ from cfg/env.yaml's,
    as overrides (a changed reward: its changed fields); the run's own keys (start states among them) left out."""
    changed: dict[str, Any] = {}
    for key, default in _policy_env_defaults().items():
        if key not in config:
            continue
        value = config[key]
        if isinstance(default, dict) and isinstance(value, dict):
            fields = {k: v for k, v in value.items() if default.get(k) != v}
            if fields:
                changed[key] = fields
        elif value != default:
            changed[key] = value
    return changed


def training_aids(r: Result) -> str | None:
    """The non-paper training aids of a run (start states, arm action, reward, scene and PPO overrides), or None."""
    def overrides(key: str) -> dict:
        value = r.config.get(key)
        return value if isinstance(value, dict) else {}

    env = overrides("env_overrides")
    if r.kind == "student_eval" and "env_overrides" not in r.config:
        env = changed_env_settings(r.config)  # written before students recorded their teachers' recipe
    reward = env.get("reward")
    aids = []
    if env.get("start_state_fraction"):
        aids.append(f"start states {env['start_state_fraction']}")
        aids += [f"stages {'+'.join(env['start_state_stages'])}"] if env.get("start_state_stages") else []
    aids += [f"arm_action {env['arm_action']}"] if env.get("arm_action", "absolute") != "absolute" else []
    aids += [f"success_rule {env['success_rule']}"] if env.get("success_rule", "consecutive") != "consecutive" else []
    aids += [f"{k} {v}" for k, v in sorted(reward.items())] if isinstance(reward, dict) else []
    aids += [f"{k} {v}" for k, v in sorted(env.items()) if k not in _ENV_AIDS_NAMED]  # e.g. reset_arm_noise_unit
    aids += [f"{k} {v}" for k, v in sorted(overrides("scene_overrides").items()) if k not in RUN_SCENE_KEYS]
    aids += [f"{k.rsplit('.', 1)[-1]} {v}" for k, v in sorted(overrides("ppo_overrides").items())]
    return ", ".join(aids) or None


@functools.cache
def recipe_names_by_aids() -> dict[str, str]:
    """Training-aids text (:func:`training_aids`) -> the name of the cfg/recipes/ file whose overrides make exactly
    those aids, so that a row trained with ``--recipe NAME`` reads NAME instead of a list of settings."""
    from crossdex.rl.config import load_recipe, recipe_names

    out = {}
    for name in recipe_names():
        recipe = load_recipe(name)
        config = {"env_overrides": recipe["env"], "scene_overrides": recipe["scene"], "ppo_overrides": recipe["ppo"]}
        aids = training_aids(Result(Path(name), "teacher_eval", "", "", {}, config))
        if aids:
            out.setdefault(aids, name)
    return out


# ------------------------------------------------------------------------------------------------ tables


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def row(self, *labels: str) -> dict[str, str]:
        """The first row whose leading cells are ``labels``, as column -> cell."""
        for row in self.rows:
            if tuple(row[: len(labels)]) == labels:
                return dict(zip(self.columns, row))
        raise KeyError(f"table {self.title!r} has no row {labels}")

    def markdown(self) -> str:
        esc = lambda s: str(s).replace("|", "\\|")  # noqa: E731
        lines = [f"## {self.title}", ""]
        if self.notes:
            lines += [*self.notes, ""]
        lines.append("| " + " | ".join(map(esc, self.columns)) + " |")
        lines.append("|" + "---|" * len(self.columns))
        lines += ["| " + " | ".join(map(esc, row)) + " |" for row in self.rows]
        return "\n".join(lines) + "\n"


def with_fit_column(t: Table, fit: dict[str, str]) -> Table:
    """``t`` with a "net vs optimizer, mm" column after the recipe: each row's cell from ``fit`` by its first cell."""
    t.columns.insert(2, "net vs optimizer, mm")
    for row in t.rows:
        row.insert(2, fit.get(row[0], NOT_RUN))
    return t


def paper_order(hands: Iterable[str]) -> list[str]:
    """Hands in the paper's column order (Shadow, Allegro, SVH, Ability; LEAP, Inspire), others after."""
    return sorted(hands, key=lambda h: (HAND_ORDER.index(h) if h in HAND_ORDER else len(HAND_ORDER), h))


def paper_numbers() -> dict[str, Any]:
    return read_yaml(CFG_DIR / "paper_results.yaml")


def default_ablations(method: str) -> dict[str, str]:
    """The knob values of a method as cfg/baselines.yaml defines it (non-paper methods: CrossDex's)."""
    return ablation_values(method_overrides(method if method in method_names() else "crossdex"))


# success rule -> (main table title, the criterion its note names)
MAIN_TABLES = {
    "consecutive": ("Main results: success rate per hand", "30-step success criterion (30 lifted steps in a row, "
                    "the paper's text)"),
    "forced_lift": ("Main results, the official code's test: success rate per hand",
                    "the official code's test (`forced_lift`: the targets freeze at the first lifted step, success "
                    "after 30 lifted steps)"),
}


CPU_RULES = {"consecutive": "30 lifted steps in a row", "forced_lift": "the official code's test"}
CPU_NOTE = ("Tens of envs and well under a million samples per run: the debugging runs of the set-ups that led to the "
            "GPU recipes (docs/training.md), kept for the record, not results.")


class Tabulator:
    """Builds the tables from a list of results and remembers which results some table used."""

    def __init__(self, results: Sequence[Result]):
        self.results = list(results)
        self.matched: set[int] = set()
        self._views: dict[tuple[int, str, str | None], Result | None] = {}  # (id, rule, start) -> it scored so
        self.paper = paper_numbers()
        self.train, self.test = paper_order(train_hand_names()), paper_order(test_hand_names())
        self.recipes = run_recipes(self.results)
        self.trained_on = run_training_devices(self.results)
        firsts: dict[str, str] = {}
        for r in sorted(self.results, key=lambda r: r.date):
            firsts.setdefault(self.recipe(r), r.date)
        # the paper's recipe first, then in the order the recipes were first used
        self._recipe_rank = {rec: i for i, rec in enumerate(sorted(firsts, key=lambda k: (k != PAPER_RECIPE,
                                                                                         firsts[k], k)))}

    def recipe(self, r: Result) -> str:
        """The training recipe of a result: its own overrides where it records them (training results, newer
        evaluations), else its run's."""
        if "env_overrides" in r.config:
            aids = training_aids(r) or PAPER_RECIPE
        else:
            aids = self.recipes.get(r.run, UNRECORDED_RECIPE)
        return recipe_names_by_aids().get(aids, aids)

    def by_recipe(self, results: Iterable[Result]) -> list[tuple[str, list[Result]]]:
        """``results`` grouped by training recipe, the paper's first, then by first use."""
        groups = group_by(results, self.recipe)
        return sorted(groups.items(), key=lambda kv: self._recipe_rank[kv[0]])

    def scored(self, r: Result, rule: str, start: str | None = None) -> Result | None:
        """``r`` scored by ``rule`` from ``start`` (:meth:`Result.under_rule`), the same object on every call."""
        key = (id(r), rule, start)
        if key not in self._views:
            self._views[key] = r.under_rule(rule, start)
        return self._views[key]

    def select(self, kind: str, method: str | None = None, rule: str = "consecutive", start: str | None = None,
               **knobs: str) -> list[Result]:
        """Results of ``kind`` (and ``method``, with the method's default knobs except ``knobs``) scored by success rule
        ``rule`` from start distribution ``start`` (None: each run's own; one scoring protocol per table)."""
        out = []
        for original in self.results:
            r = self.scored(original, rule, start)
            if r is None or r.kind != kind or (method is not None and r.method != method):
                continue
            if r.config.get("eval_env_overrides"):  # evaluated in other settings than it was trained in
                continue
            if method is not None and r.ablations != {**default_ablations(method), **knobs}:
                continue
            out.append(r)
            self.matched.add(id(original))
        return out

    # -------------------------------------------------------------------------------------- main results
    def _hand_row(self, policy: str, method: str, objects: str, recipe: str, pooled: Pooled,
                  trained_on: str | None = None) -> list[str]:
        where = f"trained on {trained_on} · " if trained_on and pooled.results else ""
        return [policy, method, objects, recipe, *[hand_cell(pooled, h) for h in self.train],
                hand_mean(pooled, self.train), *[hand_cell(pooled, h) for h in self.test],
                hand_mean(pooled, self.test), where + protocol(pooled.results)]

    def _paper_row(self, policy: str, entry: dict) -> list[str]:
        return [f"{policy}, {PAPER}", "crossdex", entry["objects"], "as reported", *[DASH] * len(self.train),
                fmt(entry["train"]), *[DASH] * len(self.test), fmt(entry["unseen"]), f"{entry['objects']}, as reported"]

    def main_table(self, rule: str = "consecutive", cpu: bool = False) -> Table:
        """Success per hand of every teacher and student scored by ``rule``: ``consecutive`` (the paper's text, 30
        lifted steps in a row) or ``forced_lift`` (the official code's test). ``cpu``: only the runs trained at CPU
        scale (development runs, a table of their own), else every other run."""
        cols = ["policy", "method", "objects", "recipe", *self.train, "train avg", *self.test, "unseen avg",
                "protocol"]
        title, criterion = MAIN_TABLES[rule]
        notes = [f"Training hands: {', '.join(self.train)}; unseen (zero-shot): {', '.join(self.test)}. "
                 f"Deterministic policy, {criterion}. One row per object and training recipe (the run's "
                 "non-paper training aids, or the name of the cfg/recipes/ file that sets exactly those; \"paper\": "
                 "none), a mean row where a recipe spans several objects. `*`: not every run (seed) or object of "
                 "the row has that hand; the value is the mean over those that do."]
        if cpu:
            title = f"Development runs trained on the CPU ({CPU_RULES[rule]})"
            notes = [*notes, CPU_NOTE]
        elif rule == "consecutive":
            notes.append("Runs trained on the CPU (tens of envs) are in the development tables at the end.")
        t = Table(title, cols, notes=notes)
        for policy, kind, paper in (("state teacher", "teacher_eval", "state"), ("vision student", "student_eval",
                                                                                 "student")):
            for method in method_names():
                grouped = self.by_recipe(self.select(kind, method, rule))
                shown = 0
                for recipe, recipe_results in grouped:
                    # runs of one recipe trained on the CPU (tens of envs) and on a GPU (thousands): separate rows
                    by_device = group_by(recipe_results, lambda r: self.trained_on.get(r.run, ""))
                    for trained_on in sorted(by_device, key=lambda d: (d != "GPU", d)):
                        if (trained_on == "CPU") != cpu:
                            continue
                        by_objects = group_by(by_device[trained_on], lambda r: r.objects)
                        pools = []
                        for objects in sorted(by_objects):
                            pools.append(pool_runs(by_objects[objects]))
                            t.rows.append(self._hand_row(policy, method, describe_objects(objects), recipe, pools[-1],
                                                         trained_on))
                        if len(pools) > 1:
                            t.rows.append(self._hand_row(policy, method, f"mean of {len(pools)} object sets"
                                                         if kind == "student_eval" else
                                                         f"mean of {len(pools)} objects", recipe, mean_over(pools),
                                                         trained_on))
                        shown += 1
                if not shown and not cpu:
                    t.rows.append(self._hand_row(policy, method, DASH, DASH, Pooled({}, [])))
            if not cpu:
                t.rows.append(self._paper_row(policy, self.paper["main"][paper]))
        return t

    # -------------------------------------------------------------------------------------- headline
    def newest_setup(self, results: Sequence[Result]) -> list[Result]:
        """Of ``results``, those of the setup (objects and recipe) whose newest training result is the newest."""
        groups = group_by(results, lambda r: (r.objects, self.recipe(r)))
        if not groups:
            return []

        def trained(rs: list[Result]) -> str:
            dates = [r.date for r in rs if "iters" in r.config] or [r.date for r in rs]
            return max(dates)

        return max(groups.values(), key=trained)

    def headline_table(self) -> Table:
        """The paper's YCB-5 protocol at a glance: per policy and method the GPU-trained runs of each ablation object's
        newest setup, pooled, then the mean over objects, under both success rules, beside the paper."""
        ycb5 = OBJECT_SETS["ycb5"]
        cols = ["policy", "method", "objects", "train avg", "unseen avg", "train avg, official test",
                "unseen avg, official test", "train avg, official test and start", "unseen avg, official test and start",
                "paper train / unseen", "recipe", "protocol"]
        t = Table("Headline: the paper's YCB-5 protocol", cols, notes=[
            f"State teachers: per object of YCB-5 ({', '.join(ycb5)}) the runs trained on a GPU under that object's "
            "newest recipe (all its seeds pooled, older recipes left to the main tables), then the mean over the "
            "objects that have one under the column's rule (\"(4/5)\": four of the five; `*`: a hand missing in some "
            "run). Vision students: the newest GPU-trained student setup "
            "(its objects, its recipe). First pair of columns: 30 lifted steps in a row (the paper's text); second "
            "pair: the official code's test, both from the run's own start; third pair: the official code's test from "
            "its start distribution (cfg/starts.yaml: the zero pose, 0.2 x joint range noise), the paper's protocol "
            "(runs evaluated so since 2026-12-24). Train avg: Shadow, Allegro, SVH, Ability; unseen avg: LEAP and Inspire, "
            "zero-shot. The per-hand values are in the main tables below."])
        rules = (("consecutive", None), ("forced_lift", None), ("forced_lift", "official"))
        for policy, kind, paper in (("state teacher", "teacher_eval", "state"), ("vision student", "student_eval",
                                                                                 "student")):
            for method in method_names():
                scored = {rule: [r for r in self.select(kind, method, *rule) if "GPU" in self.trained_on.get(r.run, "")]
                          for rule in rules}
                either = [r for rule in rules for r in scored[rule]]
                # one setup per object (teachers) or one in all (students), chosen over both rules' results
                if kind == "teacher_eval":
                    chosen = [g for o in ycb5 if (g := self.newest_setup([r for r in either if r.objects == (o,)]))]
                else:
                    chosen = [g for g in [self.newest_setup(either)] if g]
                keys = [(g[0].objects, self.recipe(g[0])) for g in chosen]
                cells, used = [], {}
                for rule in rules:
                    groups = [g for key in keys if (g := [r for r in scored[rule]
                                                          if (r.objects, self.recipe(r)) == key])]
                    pooled = mean_over([pool_runs(g) for g in groups]) if groups else Pooled({}, [])
                    pair = [hand_mean(pooled, self.train), hand_mean(pooled, self.test)]
                    if kind == "teacher_eval" and 0 < len(groups) < len(ycb5):
                        pair = [c if c == NOT_RUN else f"{c} ({len(groups)}/{len(ycb5)})" for c in pair]
                    cells += pair
                    used.update({id(r): r for r in pooled.results})
                objects = [o for objs, _ in keys for o in objs]
                if kind == "teacher_eval" and 0 < len(objects) < len(ycb5):
                    where = f"{len(objects)} of YCB-5 (no {', '.join(o for o in ycb5 if o not in objects)})"
                elif kind == "teacher_eval":
                    where = "YCB-5" if objects else DASH
                else:
                    where = describe_objects(objects) if objects else DASH
                ref = self.paper["main"][paper] if method == "crossdex" else None
                ref_cell = f"{fmt(ref['train'])} / {fmt(ref['unseen'])} ({ref['objects']})" if ref else DASH
                recipes = list(dict.fromkeys(recipe for _, recipe in keys))
                t.rows.append([policy, method, where, *cells, ref_cell, "; ".join(recipes) or DASH,
                               protocol(list(used.values()))])
        return t

    # -------------------------------------------------------------------------------------- finetuning
    def finetune_table(self) -> Table:
        cols = ["method", "β (KL)", "hand", "objects", "recipe", "success", "paper", "protocol"]
        t = Table("Finetuning on an unseen hand", cols, notes=[
            "PPO + β·KL(π‖π0) from a pretrained policy (`make finetune`); No-Pretrain: same env, random init, "
            "β = 0. Success on the finetuned hand; rows over several objects are the mean over objects."])
        found = [r for r in self.results if r.kind == "finetune_eval" and r.ablations == default_ablations(r.method)]
        self.matched.update(id(r) for r in found)
        methods = [*FINETUNE_METHODS, *sorted({r.method for r in found} - set(FINETUNE_METHODS))]
        paper = self.paper["finetune"]
        for method in methods:
            mine = [r for r in found if r.method == method]
            hands = sorted({str(r.metrics.get("hand")) for r in mine} | ({"leap"} if method in FINETUNE_METHODS
                                                                           else set()))
            for hand in hands:
                ref = fmt(paper.get(hand, {}).get(method)) if method in paper.get(hand, {}) else DASH
                rows = group_by([r for r in mine if r.metrics.get("hand") == hand],
                                lambda r: r.metrics.get("kl_coef"))
                if not rows:
                    t.rows.append([method, DASH, hand, DASH, DASH, NOT_RUN, ref, DASH])
                for beta, with_beta in sorted(rows.items(), key=lambda kv: (kv[0] is None, kv[0] or 0)):
                    for recipe, rs in self.by_recipe(with_beta):
                        pools = [pool_runs(g) for g in group_by(rs, lambda r: r.objects).values()]
                        values = [p.success[hand] for p in pools if hand in p.success]
                        used = [r for p in pools for r in p.results]
                        t.rows.append([method, DASH if beta is None else f"{beta:g}", hand,
                                       describe_objects(o for r in used for o in r.objects), recipe,
                                       fmt(_mean(values)) if values else NOT_RUN, ref, protocol(used)])
        return t

    # -------------------------------------------------------------------------------------- ablations
    def ablation_table(self, title: str, first: str, rows: Sequence[tuple[str, dict[str, str]]],
                       paper: dict[str, dict] | None = None, note: str = "") -> Table:
        """CrossDex state teachers with the knobs of each row changed: per hand the mean over objects.

        A knob value is compared with the default under the same training recipe: the default row shows the
        recipes some other row ran under (else it points to the main table), every other row each recipe it ran
        under. ``paper`` maps a row's (first) knob value to ``{objects, train, unseen}``."""
        cols = [first, "recipe", "train avg", "unseen avg", "paper train / unseen", "objects", "protocol"]
        t = Table(title, cols, notes=[*([note] if note else []), COMPARED_NOTE])
        default = default_ablations("crossdex")
        found = {label: self.select("teacher_eval", "crossdex", **knobs) for label, knobs in rows}
        is_default = {label: {**default, **knobs} == default for label, knobs in rows}
        compared = {self.recipe(r) for label, rs in found.items() if not is_default[label] for r in rs}
        for label, knobs in rows:
            ref = (paper or {}).get(next(iter(knobs.values()), None))
            ref_cell = f"{fmt(ref['train'])} / {fmt(ref['unseen'])} ({ref['objects']})" if ref else DASH
            groups = [(rec, rs) for rec, rs in self.by_recipe(found[label])
                      if not is_default[label] or rec in compared]
            for recipe, rs in groups:
                by_objects = group_by(rs, lambda r: r.objects)
                pooled = mean_over([pool_runs(g) for g in by_objects.values()])
                t.rows.append([label, recipe, hand_mean(pooled, self.train), hand_mean(pooled, self.test), ref_cell,
                               str(len(by_objects)), protocol(pooled.results)])
            if not groups:
                cell = "main table" if found[label] else NOT_RUN  # the default, run under no compared recipe
                t.rows.append([label, DASH, cell, cell, ref_cell, DASH, DASH])
        return t

    def retarget_table(self) -> Table:
        labels = {"position": "position", "vector": "vector", "dexpilot": "DexPilot (default)"}
        t = self.ablation_table("Ablation: retargeting objective", "objective",
                                [(labels.get(o, o), {"objective": o}) for o in ablation_choices("objective")],
                                self.paper["retarget_ablation"],
                                "State teachers; train avg = mean over the training hands, unseen avg over the "
                                "unseen hands, each a mean over objects. Net vs optimizer: the k = 9 retarget "
                                "networks' mean fingertip distance to their optimizer's solution on held-out poses "
                                "(mm, mean over the hands named in brackets; the newest net per hand), from "
                                "`retarget_train` results.")
        fit = self.retarget_fit()
        return with_fit_column(t, {labels.get(o, o): fit.get(o, NOT_RUN) for o in ablation_choices("objective")})

    def retarget_fit(self, k: int = 9, objectives: Sequence[str] | None = None) -> dict[str, str]:
        """Objective (of ``objectives``, default all) -> cell: the mean over hands of the newest k-eigengrasp net's
        ``fingertip_err_mm`` per hand, with those hands."""
        newest: dict[tuple[str, str], Result] = {}
        for r in self.results:
            if r.kind != "retarget_train" or r.config.get("k") != k:
                continue
            if objectives is not None and r.config.get("objective") not in objectives:
                continue
            hand, objective, err = r.metrics.get("hand"), r.config.get("objective"), r.metrics.get("fingertip_err_mm")
            if not isinstance(err, (int, float)) or not isinstance(hand, str) or not isinstance(objective, str):
                continue
            self.matched.add(id(r))
            key = (objective, hand)
            if key not in newest or r.date > newest[key].date:
                newest[key] = r
        cells = {}
        for objective in {o for o, _ in newest}:
            hands = paper_order(h for o, h in newest if o == objective)
            err = _mean(newest[(objective, h)].metrics["fingertip_err_mm"] for h in hands)
            cells[objective] = f"{err:.1f} ({'all six hands' if hands == list(HAND_ORDER) else ', '.join(hands)})"
        return cells

    def eigengrasp_table(self) -> Table:
        default = default_ablations("crossdex")["k"]
        names = {default: f"{default} (default)", "45": "45 (raw MANO joints)"}
        t = self.ablation_table("Ablation: number of eigengrasps k", "k",
                                [(names.get(k, k), {"k": k}) for k in ablation_choices("k")],
                                note="k = 45 is the raw 45-d MANO action: CrossDex's GRAB file of 45 components "
                                     "has the identity as its basis, so its coordinates are the standardized "
                                     "finger joint angles within per-joint bounds (docs/human-hand.md). Net vs "
                                     "optimizer: the DexPilot networks of that k, as in the retargeting table.")
        return with_fit_column(t, {names.get(k, k): self.retarget_fit(int(k), ["dexpilot"]).get("dexpilot", NOT_RUN)
                                   for k in ablation_choices("k")})

    def randomization_table(self) -> Table:
        rows = [("mount randomization on (default)", {}), ("mount randomization off", {"mount_randomization": "off"}),
                ("mount offset observed", {"mount_obs": "on"}), ("hand label observed", {"embodiment_obs": "on"})]
        return self.ablation_table("Ablation: randomization and embodiment observations", "setting", rows,
                                   note="Mount randomization: Gaussian noise on the hand's mount position at every "
                                        "reset (`mount_noise_std`); off = 0.")

    # -------------------------------------------------------------------------------------- the rest
    def other_table(self, skipped: dict[str, str]) -> Table:
        t = Table("Results not tabulated above", ["kind", "files", "newest", "why"])
        for kind, rs in sorted(group_by(self.results, lambda r: r.kind).items()):
            left = [r for r in rs if id(r) not in self.matched]
            if not left:
                continue
            why = ("setup in no table (another method, knob combination, success rule or evaluation settings)"
                   if kind in TABULATED else "kind not tabulated")
            t.rows.append([kind, str(len(left)), max(left, key=lambda r: r.date).path.name, why])
        t.rows += [["unreadable", "1", name, reason] for name, reason in sorted(skipped.items())]
        return t
