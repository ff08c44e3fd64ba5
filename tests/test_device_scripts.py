"""tools/device/launch.sh on this machine, with run.sh replaced by a stub that records its arguments: which jobs a
launch starts, under which names, with which arguments (the GPU machine's jobs are started the same way)."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STUB = 'echo "TAG=${TAG:-} $*" > $OUT/args\n'


@pytest.fixture()
def tree(tmp_path: Path) -> Path:
    """A tree with the device scripts, an empty .devassets and the stub run.sh; HOME is tmp_path/home."""
    tree = tmp_path / "tree"
    (tree / "tools").mkdir(parents=True)
    shutil.copytree(ROOT / "tools" / "device", tree / "tools" / "device")
    (tree / "tools" / "device" / "run.sh").write_text(STUB)
    (tree / ".devassets").mkdir()
    (tmp_path / "home").mkdir()
    return tree


def launch(tree: Path, **env: str) -> dict[str, str]:
    """Run launch.sh with ``env`` and return each job's recorded run.sh arguments by job name."""
    home = tree.parent / "home"
    full = {**os.environ, "HOME": str(home), "OUT": str(tree.parent / "out"), "LIMIT": "3", "STOP_IN": "100", **env}
    (tree.parent / "out").mkdir(exist_ok=True)
    done = subprocess.run(["bash", "tools/device/launch.sh", "--recipe", "grasp-curriculum"], cwd=tree, env=full,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    jobs = home / "jobs"
    deadline = time.time() + 20
    while time.time() < deadline and not all((d / "rc").exists() for d in jobs.iterdir()):
        time.sleep(0.2)
    return {d.name: (d / "args").read_text().strip() for d in sorted(jobs.iterdir())}


def test_a_tagged_object_is_a_second_teacher_with_its_own_arguments(tree):
    jobs = launch(tree, OBJS="025_mug 025_mug@mt_raw_a", EXTRA_025_mug_mt_raw_a="--method mt_raw_a",
                  EXTRA_025_mug="--seed 3")
    assert set(jobs) == {"025_mug", "025_mug-mt_raw_a"}
    plain, tagged = jobs["025_mug"].split(), jobs["025_mug-mt_raw_a"].split()
    assert plain[:3] == ["TAG=", "teacher", "025_mug"] and tagged[:3] == ["TAG=mt_raw_a", "teacher", "025_mug"]
    assert "--recipe" in plain and plain[-2:] == ["--seed", "3"] and "--method" not in plain
    assert tagged[-2:] == ["--method", "mt_raw_a"] and "--seed" not in tagged


def test_the_student_benchmark_is_a_job_of_its_own(tree):
    jobs = launch(tree, OBJS="", BENCH_STUDENT="1")
    assert jobs == {"bench-student": "TAG= bench-student --device cuda --steps 10"}
