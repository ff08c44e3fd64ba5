"""Teachers of several objects side by side (``crossdex teachers``): one ``crossdex teacher`` process per object."""

from __future__ import annotations

import json

import pytest
from conftest import command, parsed

from crossdex.cli.common import UsageError
from crossdex.cli.teachers import parse
from crossdex.errors import ConfigError
from crossdex.rl.checkpoint import load_checkpoint

TEACHER = ["--hands", "allegro", "--envs", "8", "--iters", "1", "--device", "cpu", "--eval-episodes", "2",
           "--eval-envs", "2", "--eval-hands", "train", "--eval-rules", "forced_lift", "--allow-standin-retarget",
           "--no-record", "--env", "episode_length=20"]


def objects(argv: list[str]) -> tuple[list[str], list[str]]:
    """The objects and the teachers' arguments of ``crossdex teachers ARGV``."""
    args = parsed("teachers", argv)
    return parse(args, args.passed_on), args.passed_on


def test_per_object_flags_and_repeated_objects_are_refused():
    with pytest.raises(UsageError, match="--object: set per object"):
        objects(["--objects", "025_mug,054_softball", "--object", "025_mug"])
    with pytest.raises(ConfigError, match="named twice"):
        objects(["--objects", "025_mug,025_mug"])
    found, rest = objects(["--objects", "ycb5", "--recipe", "grasp-curriculum"])
    assert len(found) == 5 and rest == ["--recipe", "grasp-curriculum"]  # a set, the rest passed on


def test_two_teachers_train_side_by_side(tmp_path):
    status = command("teachers")(["--objects", "025_mug,054_softball", "--runs-root", str(tmp_path / "runs"),
                                  *TEACHER, "--results-dir", str(tmp_path / "results")])
    assert status == {"025_mug": 0, "054_softball": 0}
    for obj in status:
        run = tmp_path / "runs" / obj
        assert load_checkpoint(run / "model_0.pt")["infos"]["env"]["objects"] == [obj]  # each its own object
        assert "result: " in (run / "train.log").read_text()
        (result,) = (tmp_path / "results").glob(f"teacher_eval-{obj}-*.json")
        assert json.loads(result.read_text())["metrics"]["object"] == obj
