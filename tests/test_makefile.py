"""The Makefile and the docs agree: every ``VAR=`` the docs give a target is one its recipe reads, and the
evaluation episodes and the distillation objects reach the commands, which are ``crossdex`` subcommands."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
DOCUMENTED = ("EPISODES", "FROM", "OBJS", "HANDS", "ENVS", "ITERS")


def makefile_parts() -> tuple[dict[str, str], dict[str, str]]:
    """``({variable: value}, {target: recipe})`` of the Makefile (continued lines joined)."""
    text = (ROOT / "Makefile").read_text().replace("\\\n", " ")
    variables, recipes, target = {}, {}, None
    for line in text.splitlines():
        if line.startswith("\t") and target:
            recipes[target] += line + "\n"
            continue
        target = None
        if m := re.match(r"([A-Z_]+)\s*[?:]?=(.*)", line):
            variables[m[1]] = m[2]
        elif m := re.match(r"([a-z][\w-]*):", line):
            target = m[1]
            recipes[target] = line.partition("#")[0] + "\n"
    return variables, recipes


def used_variables(text: str, variables: dict[str, str], seen: frozenset = frozenset()) -> set[str]:
    """The variables ``text`` reads, through the variables it expands and the environment of the shell scripts it
    runs (make passes its command-line variables to them)."""
    used = set(re.findall(r"\$\(([A-Z_]+)\)", text)) - seen
    for script in re.findall(r"\bbash (\S+\.sh)", text):
        used |= set(re.findall(r"\$\{?([A-Z_]+)", (ROOT / script).read_text()))
    for name in list(used):
        used |= used_variables(variables.get(name, ""), variables, seen | used)
    return used


def documented_settings(targets: set[str]) -> list[tuple[str, str, str]]:
    """``(doc, target, VAR)`` for each ``make target ... VAR=`` of the docs (up to the next backtick or make)."""
    found = []
    for doc in DOCS:
        for segment in re.split(r"\bmake ", doc.read_text())[1:]:
            target = segment.split(maxsplit=1)[0] if segment.strip() else ""
            if target in targets:
                words = segment.split("`")[0].split("\n")[0]
                found += [(doc.name, target, var) for var in re.findall(r"\b([A-Z][A-Z_]*)=", words)]
    return found


def test_every_variable_the_docs_give_a_target_is_read_by_its_recipe():
    variables, recipes = makefile_parts()
    found = documented_settings(set(recipes))
    assert {var for _, _, var in found} >= set(DOCUMENTED)  # the docs name each of them
    wrong = [(doc, f"make {target} {var}=") for doc, target, var in found
             if var not in used_variables(recipes[target], variables)]
    assert not wrong, f"the docs give these targets a variable their recipe ignores: {wrong}"


def test_the_documented_variables_are_read_by_the_targets_that_document_them():
    variables, recipes = makefile_parts()
    for target, names in {"teacher": ("EPISODES", "HANDS", "ENVS", "ITERS"), "finetune": ("EPISODES", "FROM"),
                          "distill": ("EPISODES", "OBJS", "HANDS", "ENVS", "ITERS"), "eval": ("EPISODES",)}.items():
        assert set(names) <= used_variables(recipes[target], variables), target


@pytest.mark.skipif(shutil.which("make") is None, reason="no make")
def test_episodes_reach_the_commands_and_distill_defaults_to_ycb5():
    out = subprocess.run(["make", "-n", "teacher", "distill", "finetune", "eval", "CKPT=x", "EPISODES=7",
                          "DEVICE=cpu"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.count("--eval-episodes 7") == 3 and out.count("--episodes 7") == 1
    assert "--objects ycb5" in out
    plain = subprocess.run(["make", "-n", "teacher", "DEVICE=cpu"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout
    assert "episodes" not in plain  # no EPISODES: the command picks its default


@pytest.mark.skipif(shutil.which("make") is None, reason="no make")
def test_targets_run_crossdex_subcommands_whose_options_exist():
    """Each command target runs ``$(BIN)/crossdex <sub>`` and every option it passes parses; a multi-GPU teacher
    runs the same subcommand through torch.distributed.run."""
    from crossdex.cli import COMMANDS, parse

    targets = {"demo": "demo", "grasp-check": "grasp-check", "start-states": "start-states",
               "fall-report": "fall-report", "approach-report": "approach-report", "assets": "objects",
               "retarget": "retarget", "hand-check": "hand-check", "teacher": "teacher", "teachers": "teachers",
               "distill": "distill", "finetune": "finetune", "tables": "tables", "publish": "publish", "eval": "eval",
               "render": "render"}
    for target, sub in targets.items():
        out = subprocess.run(["make", "-n", target, "DEVICE=cpu", "CKPT=x.pt", "FILES=a.json", "FINISH=100",
                              "SCENE=cone=elliptic", "RESUME=1", "FROM=x.pt", "PUBLISH=1"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout.replace("\\\n", " ")
        [line] = [ln for ln in out.splitlines() if "/crossdex " in ln]
        argv = shlex.split(line.split("/crossdex ", 1)[1])
        assert argv[0] == sub and sub in COMMANDS, (target, line)
        args, _ = parse(argv)  # an option the subcommand lacks exits with status 2
        assert args.command == sub
    multi = subprocess.run(["make", "-n", "teacher", "GPUS=2", "DEVICE=cpu"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout
    assert re.search(r"-m torch\.distributed\.run --standalone --nproc_per_node=2 -m crossdex\.cli teacher --object",
                     multi), multi
