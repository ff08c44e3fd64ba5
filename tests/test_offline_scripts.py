"""tools/offline on this machine (docs/offline.md): parts that arrive one at a time are unpacked once all are there;
start.sh, with job.sh replaced by a stub that records its arguments, starts the jobs it is asked for with their
arguments and deadline, naming the commit of the tree it runs; gather.sh copies finished jobs' outputs within
optional caps."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STUB = ('echo "TAG=${TAG:-} $*" > $JOB_DIR/args; echo "$CROSSDEX_COMMIT" > $JOB_DIR/commit\n'
        'echo "${AFTER:-}" > $JOB_DIR/after\n')


@pytest.fixture()
def tree(tmp_path: Path) -> Path:
    """A tree with the offline scripts and the stub job.sh; HOME is tmp_path/home, NODE_DIR tmp_path/node."""
    tree = tmp_path / "tree"
    (tree / "tools").mkdir(parents=True)
    shutil.copytree(ROOT / "tools" / "offline", tree / "tools" / "offline")
    (tree / "tools" / "offline" / "job.sh").write_text(STUB)
    (tmp_path / "home").mkdir()
    return tree


def sh(tree: Path, script: str, *args: str, check: bool = True, **env: str) -> subprocess.CompletedProcess:
    full = {**os.environ, "HOME": str(tree.parent / "home"), "NODE_DIR": str(tree.parent / "node"), **env}
    done = subprocess.run(["bash", f"tools/offline/{script}", *args], cwd=tree, env=full, capture_output=True,
                          text=True, timeout=60)
    if check:
        assert done.returncode == 0, done.stdout + done.stderr
    return done


def start(tree: Path, **env: str) -> dict[str, str]:
    """Run start.sh with ``env``, wait for its jobs, and return each job's recorded job.sh arguments by name."""
    sh(tree, "start.sh", "--recipe", "grasp-curriculum", **{"STOP_IN": "100", **env})
    jobs = tree.parent / "node" / "jobs"
    deadline = time.time() + 20
    while time.time() < deadline and not all((d / "rc").exists() for d in jobs.iterdir()):
        time.sleep(0.2)
    return {d.name: (d / "args").read_text().strip() for d in sorted(jobs.iterdir())}


def test_a_tagged_object_is_a_second_teacher_with_its_own_arguments(tree):
    jobs = start(tree, OBJS="025_mug 025_mug@mt_raw_a", EXTRA_025_mug_mt_raw_a="--method mt_raw_a",
                 EXTRA_025_mug="--seed 3")
    assert set(jobs) == {"025_mug", "025_mug-mt_raw_a"}
    plain, tagged = jobs["025_mug"].split(), jobs["025_mug-mt_raw_a"].split()
    assert plain[:3] == ["TAG=", "teacher", "025_mug"] and tagged[:3] == ["TAG=mt_raw_a", "teacher", "025_mug"]
    assert "--recipe" in plain and plain[-2:] == ["--seed", "3"] and "--method" not in plain
    assert tagged[-2:] == ["--method", "mt_raw_a"] and "--seed" not in tagged
    stop_at = int(plain[plain.index("--stop-at") + 1])
    assert abs(stop_at - (time.time() + 100)) < 30  # STOP_IN seconds from the start


def test_the_student_benchmark_is_a_job_of_its_own(tree):
    jobs = start(tree, OBJS="", BENCH_STUDENT="1")
    assert jobs == {"bench-student": "TAG= bench-student --device cuda --steps 10"}


def test_a_benchmark_after_the_others_waits_for_every_other_job(tree):
    jobs = start(tree, OBJS="025_mug 031_spoon", CHECK="1", BENCH="--envs 8192 --steps 50", BENCH_AFTER="1")
    assert jobs["bench"] == "TAG= bench --envs 8192 --steps 50"
    after = (tree.parent / "node" / "jobs" / "bench" / "after").read_text().split()
    assert sorted(after) == ["025_mug", "031_spoon", "step-graph-check"]


def test_a_start_needs_a_deadline(tree):
    done = sh(tree, "start.sh", check=False, OBJS="025_mug")
    assert done.returncode == 2 and "STOP_IN" in done.stderr
    assert not (tree.parent / "node" / "jobs").exists() or not any((tree.parent / "node" / "jobs").iterdir())


def pack(tree: Path, src: Path, name: str, size: str) -> list[str]:
    """``src`` packed as the stream ``name`` into the tree's bundle; the part names."""
    subprocess.run(["bash", "-c", f'source tools/offline/lib.sh && pack_stream {name} "$1" .bundle {size}', "_",
                    str(src)], cwd=tree, check=True)
    return sorted(p.name for p in (tree / ".bundle").glob(f"{name}.[0-9]*"))


def test_parts_sent_one_at_a_time_are_unpacked_once_all_are_there(tree, tmp_path):
    src = tmp_path / "src"
    (src / "pkg").mkdir(parents=True)
    (src / "pkg" / "data.bin").write_bytes(os.urandom(5000))  # incompressible: several parts of 2 KiB
    parts = pack(tree, src, "site", "2K")
    assert len(parts) >= 3
    kept = tmp_path / "parts"
    shutil.move(tree / ".bundle", kept)
    for i, part in enumerate(parts):  # each copy brings the index and one part
        (tree / ".bundle").mkdir()
        shutil.copytree(kept / "index", tree / ".bundle" / "index")
        shutil.copy(kept / part, tree / ".bundle" / part)
        out = sh(tree, "unpack.sh").stdout
        site = tmp_path / "node" / "site" / "pkg" / "data.bin"
        if i < len(parts) - 1:
            assert f"site: {i + 1} of {len(parts)} parts here" in out and not site.exists()
        else:
            assert "site: unpacked" in out and site.read_bytes() == (src / "pkg" / "data.bin").read_bytes()
        shutil.rmtree(tree / ".bundle")
    assert not list((tmp_path / "node" / "stage").glob("site.*"))
    shutil.copytree(kept, tree / ".bundle")
    assert "unpacked" not in sh(tree, "unpack.sh").stdout  # the same parts again: nothing to do


def test_a_damaged_part_is_not_unpacked(tree, tmp_path):
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "f").write_bytes(os.urandom(3000))
    parts = pack(tree, tmp_path / "src", "data", "2K")
    (tree / ".bundle" / parts[0]).write_bytes(b"x")
    done = sh(tree, "unpack.sh", check=False)
    assert done.returncode == 1 and "damaged" in done.stderr and not (tmp_path / "node" / "data").exists()


@pytest.mark.skipif(shutil.which("git") is None, reason="no git")
def test_the_jobs_name_the_commit_of_the_tree_that_was_sent(tree, tmp_path):
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    (tree / "code.py").write_text("x = 1\n")
    subprocess.run([*git, "init", "-q"], cwd=tree, check=True)
    subprocess.run([*git, "add", "code.py", "tools"], cwd=tree, check=True)
    subprocess.run([*git, "commit", "-qm", "one"], cwd=tree, check=True)
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tree, capture_output=True, text=True).stdout.strip()
    subprocess.run(["bash", "-c", "source tools/offline/lib.sh && record_tree"], cwd=tree, check=True)
    sent = tmp_path / "sent"  # the tree as it reaches the node: no .git
    shutil.copytree(tree, sent, ignore=shutil.ignore_patterns(".git"))

    def commit() -> str:
        return subprocess.run(["bash", "-c", "source tools/offline/lib.sh && tree_commit"], cwd=sent,
                              capture_output=True, text=True).stdout.strip()

    assert commit() == head
    jobs = start(sent, OBJS="025_mug")
    assert jobs and (tmp_path / "node" / "jobs" / "025_mug" / "commit").read_text().strip() == head
    (sent / "code.py").write_text("x = 2\n")  # changed after the record: not the recorded commit any more
    assert commit() == head + "-modified"


def job(node: Path, name: str, files: dict[str, int]) -> None:
    """A finished job ``name`` whose outputs are ``files`` (name: size in bytes)."""
    d = node / "jobs" / name
    d.mkdir(parents=True)
    for f, size in files.items():
        (d / f).write_bytes(os.urandom(size))
    (d / "rc").write_text("0\n")


def test_gather_copies_each_finished_job_once_within_the_caps(tree, tmp_path):
    node, out = tmp_path / "node", tmp_path / "out"
    job(node, "a", {"run-a.tgz": 3000, "a-model_5-slim.pt": 9000})
    job(node, "b", {"run-b.tgz": 3000})
    running = node / "jobs" / "c"
    running.mkdir()
    (running / "run-c.tgz").write_bytes(b"x")
    sh(tree, "gather.sh", OUTPUT_DIR=str(out), MAX_FILES="4", SPLIT_SIZE="4K")
    # a's slim checkpoint comes in three parts, which leaves no room for b; c is still running
    assert sorted(p.name for p in out.iterdir()) == ["a-model_5-slim.pt.part0", "a-model_5-slim.pt.part1",
                                                     "a-model_5-slim.pt.part2", "run-a.tgz"]
    joined = b"".join((out / f"a-model_5-slim.pt.part{i}").read_bytes() for i in range(3))
    assert joined == (node / "jobs" / "a" / "a-model_5-slim.pt").read_bytes()
    shutil.rmtree(out)
    sh(tree, "watch.sh", OUTPUT_DIR=str(out), WAIT="0")  # no caps: b now, a not again
    assert sorted(p.name for p in out.iterdir()) == ["run-b.tgz"]


def test_a_gathered_kernel_cache_is_unpacked_into_the_next_nodes_cache(tree, tmp_path):
    kernels = tmp_path / "node" / "kernels" / "wp_abc"
    kernels.mkdir(parents=True)
    (kernels / "module.o").write_bytes(os.urandom(3000))
    (kernels / "module.cu").write_text("// a source warp regenerates")
    out = tmp_path / "out"
    sh(tree, "gather.sh", OUTPUT_DIR=str(out), KERNELS="1", PART_SIZE="2K")
    parts = sorted(p.name for p in out.glob("kernels.*"))
    assert len(parts) == 2 and (out / "index" / "kernels.sha256").exists()
    (tree / ".bundle" / "index").mkdir(parents=True)
    for p in parts:
        shutil.copy(out / p, tree / ".bundle" / p)
    shutil.copy(out / "index" / "kernels.sha256", tree / ".bundle" / "index")
    sh(tree, "unpack.sh", NODE_DIR=str(tmp_path / "next"))
    cache = tmp_path / "next" / "kernels" / "wp_abc"
    assert (cache / "module.o").read_bytes() == (kernels / "module.o").read_bytes()
    assert not (cache / "module.cu").exists()
