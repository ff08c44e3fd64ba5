"""Bad input ends every command with one clear line and a non-zero exit status, never a traceback; and a teacher
killed with SIGKILL at random points resumes each time from its newest checkpoint.

Each row of the table runs one command line as ``crossdex SUB`` or ``python tools/X.py`` would, in its own
process (``tests/cli_fork.py``: forked from one interpreter that imported the commands once, since importing
them takes seconds and a bad input fails in well under one), with ``CROSSDEX_OUT`` in a temporary folder.
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from crossdex.envs import load_env_cfg
from crossdex.paths import asset_root
from crossdex.rl.checkpoint import checkpoints_by_iteration, load_checkpoint
from crossdex.rl.env_settings import settings_infos
from crossdex.scene.config import load_scene_cfg

REPO_ROOT = Path(__file__).resolve().parents[1]
CLI = ["-m", "crossdex.cli"]
TEACHER = [*CLI, "teacher", "--object", "box", "--hands", "allegro", "--envs", "4", "--iters", "1",
           "--device", "cpu", "--no-record"]
EVAL = [*CLI, "eval", "--device", "cpu", "--envs-per-hand", "1", "--episodes", "1"]
STUDENT = [*CLI, "distill", "--device", "cpu", "--envs", "4", "--iters", "1"]
FINETUNE = [*CLI, "finetune", "--device", "cpu", "--envs", "4", "--iters", "1"]
RETARGET = [*CLI, "retarget", "--samples", "10", "--epochs", "1", "--no-result"]
VALID_HANDS = r"valid: ability, allegro, .*svh"

# (id, argv, environment, exit status, pattern of stderr's last line); "{fx}" is the folder of the fixture files.
ROWS = [
    ("teacher-unknown-hand", [*TEACHER, "--hands", "allegro,nope"], {}, 1,
     rf"^error: unknown hand 'nope'; {VALID_HANDS}$"),
    ("teacher-unknown-object", [*TEACHER, "--object", "025_mugg"], {}, 1,
     r"^error: unknown object '025_mugg'; valid: 004_sugar_box, .*025_mug, "),
    ("teacher-unknown-recipe", [*TEACHER, "--recipe", "nope"], {}, 2,
     r"error: unknown recipe 'nope'; valid: grasp-curriculum.* \(cfg/recipes/\)$"),
    ("teacher-unknown-start", [*TEACHER, "--start", "nope"], {}, 2,
     r"error: start 'nope' is not one of own, official$"),
    ("teacher-unknown-success-rule", [*TEACHER, "--eval-rules", "consecutive,nope"], {}, 2,
     r"error: success_rule 'nope' is not one of consecutive, cumulative, forced_lift$"),
    ("teacher-unknown-method", [*TEACHER, "--method", "nope"], {}, 2,
     r"error: argument --method: invalid choice: 'nope'"),
    ("teacher-unknown-env-key", [*TEACHER, "--env", "nope=1"], {}, 1,
     r"^error: cfg/env.yaml: unknown key 'nope'; valid keys: action_mode, .*fall_height, "),
    ("teacher-unknown-scene-key", [*TEACHER, "--scene", "nope=1"], {}, 1,
     r"^error: cfg/scene.yaml: unknown key 'nope'; valid keys: .*substeps"),
    ("teacher-unknown-ppo-key", [*TEACHER, "--ppo", "nope.x=1"], {}, 2,
     r"error: cfg/ppo.yaml: unknown key 'nope.x'; valid keys at the top level: actor, algorithm, critic"),
    ("teacher-env-value-of-wrong-kind", [*TEACHER, "--env", "fall_height=abc"], {}, 1,
     r"^error: cfg/env.yaml.fall_height: expected a number, got 'abc'$"),
    ("teacher-override-without-value", [*TEACHER, "--scene", "substeps"], {}, 2,
     r"error: --scene 'substeps': expected KEY=VALUE, e.g. substeps=2$"),
    ("teacher-zero-envs", [*TEACHER, "--envs", "0"], {}, 1,
     r"^error: num_envs 0 is smaller than the number of hands \(1\)$"),
    ("teacher-negative-envs", [*TEACHER, "--envs", "-5"], {}, 1, r"^error: num_envs -5 is smaller than the number"),
    ("teacher-fewer-envs-than-hands", [*TEACHER, "--hands", "allegro,ability", "--envs", "1"], {}, 1,
     r"^error: num_envs 1 is smaller than the number of hands \(2\)$"),
    ("teacher-zero-save-interval", [*TEACHER, "--save-interval", "0"], {}, 2,
     r"error: argument --save-interval: '0' is not a whole number of at least 1$"),
    ("teacher-zero-eval-episodes", [*TEACHER, "--eval-episodes", "0"], {}, 2,
     r"error: argument --eval-episodes: '0' is not a whole number of at least 1$"),
    ("teacher-unknown-eval-hand", [*TEACHER, "--eval-hands", "leap,nope"], {}, 1,
     rf"^error: unknown hand 'nope'; {VALID_HANDS}$"),
    ("teacher-envs-not-a-number", [*TEACHER, "--envs", "2.5"], {}, 2,
     r"error: argument --envs: invalid int value: '2.5'$"),
    ("teacher-resume-without-checkpoint", [*TEACHER, "--resume", "--run-dir", "{fx}/empty_run"], {}, 1,
     r"^error: --resume: no model_<iter>.pt checkpoint in .*empty_run$"),
    ("teacher-resume-other-settings", [*TEACHER, "--resume", "--run-dir", "{fx}/other_run"], {}, 1,
     r"^error: --resume: .*model_3.pt was trained with env.fall_height = 0.3, this run has 0.\d+; pass the same "
     r"--env/--scene settings, --resume-with-new-settings, or use another --run-dir$"),
    ("teacher-truncated-checkpoint", [*TEACHER, "--init-from", "{fx}/truncated.pt"], {}, 1,
     r"^error: checkpoint .*truncated.pt is corrupt or not a torch checkpoint: RuntimeError: PytorchStreamReader "
     r"failed reading zip archive: failed finding central directory.$"),
    ("teacher-resume-and-init-from", [*TEACHER, "--resume", "--init-from", "{fx}/truncated.pt"], {}, 2,
     r"error: --resume and --init-from exclude each other"),
    ("teacher-empty-asset-root", TEACHER, {"CROSSDEX_ASSETS": "{fx}/empty_assets"}, 1,
     r"^error: asset root .*empty_assets not found or lacks robots/: set CROSSDEX_ASSETS to a folder laid out as in "
     r"docs/assets.md"),
    ("teacher-malformed-urdf", TEACHER, {"CROSSDEX_ASSETS": "{fx}/bad_urdf_assets"}, 1,
     r"^error: malformed URDF .*bad_urdf_assets/robots/urdf/rm65_allegro_right.urdf: mismatched tag: line 1"),
    ("teacher-missing-hand-mesh", TEACHER, {"CROSSDEX_ASSETS": "{fx}/no_mesh_assets"}, 1,
     r"^error: URDF .*rm65_allegro_right.urdf references missing mesh file .*no_mesh_assets/robots/meshes/rm65/"
     r"rm65_base_link.stl$"),
    ("teacher-missing-object-mesh", [*TEACHER, "--object", "025_mug"], {"CROSSDEX_ASSETS": "{fx}/no_mesh_assets"}, 1,
     r"^error: mesh of object '025_mug' not found: .*no_mesh_assets/objects/ycb/025_mug/mesh.stl$"),
    ("eval-missing-checkpoint", [*EVAL, "--ckpt", "{fx}/nowhere.pt"], {}, 1,
     r"^error: checkpoint .*nowhere.pt not found$"),
    ("eval-truncated-checkpoint", [*EVAL, "--ckpt", "{fx}/truncated.pt"], {}, 1,
     r"^error: checkpoint .*truncated.pt is corrupt or not a torch checkpoint: RuntimeError: "),
    ("eval-text-file-checkpoint", [*EVAL, "--ckpt", "{fx}/text.pt"], {}, 1,
     r"^error: checkpoint .*text.pt is corrupt or not a torch checkpoint: UnpicklingError: "),
    ("eval-foreign-checkpoint", [*EVAL, "--ckpt", "{fx}/foreign.pt"], {}, 1,
     r"^error: checkpoint .*foreign.pt lacks iter and one of actor_state_dict, student_state_dict "
     r"\(has \['weights'\]\)$"),
    ("eval-checkpoint-without-env-settings", [*EVAL, "--ckpt", "{fx}/no_env.pt"], {}, 1,
     r"^error: checkpoint .*no_env.pt has no env settings \(infos.env\); it was not written by crossdex$"),
    ("eval-unknown-hand", [*EVAL, "--ckpt", "{fx}/other_run/model_3.pt", "--hands", "nope"], {}, 1,
     rf"^error: unknown hand 'nope'; {VALID_HANDS}$"),
    ("eval-unknown-success-rule", [*EVAL, "--ckpt", "{fx}/no_env.pt", "--success-rule", "nope"], {}, 2,
     r"error: argument --success-rule: invalid choice: 'nope'"),
    ("eval-zero-envs", [*EVAL, "--ckpt", "{fx}/other_run/model_3.pt", "--envs-per-hand", "0"], {}, 2,
     r"error: argument --envs-per-hand: '0' is not a whole number of at least 1$"),
    ("student-unknown-object", [*STUDENT, "--objects", "025_mug,nope"], {}, 1,
     r"^error: unknown object 'nope'; valid: "),
    ("student-zero-iters", [*STUDENT, "--iters", "0"], {}, 2,
     r"error: argument --iters: '0' is not a whole number of at least 1$"),
    ("student-unknown-hand", [*STUDENT, "--hands", "nope"], {}, 1, rf"^error: unknown hand 'nope'; {VALID_HANDS}$"),
    ("finetune-unknown-hand", [*FINETUNE, "--hand", "nope"], {}, 1, rf"^error: unknown hand 'nope'; {VALID_HANDS}$"),
    ("finetune-negative-save-interval", [*FINETUNE, "--hand", "leap", "--save-interval", "-2"], {}, 2,
     r"error: argument --save-interval: '-2' is not a whole number of at least 1$"),
    ("finetune-truncated-checkpoint", [*FINETUNE, "--hand", "leap", "--from", "{fx}/truncated.pt"], {}, 1,
     r"^error: checkpoint .*truncated.pt is corrupt or not a torch checkpoint: "),
    ("retarget-unknown-hand", [*RETARGET, "--hand", "nope"], {}, 2, rf"^error: unknown hand 'nope'; {VALID_HANDS}$"),
    ("retarget-unknown-objective", [*RETARGET, "--hand", "allegro", "--objective", "nope"], {}, 2,
     r"^error: unknown retargeting objective 'nope'; valid: dexpilot, position, vector$"),
    ("retarget-bad-k", [*RETARGET, "--hand", "allegro", "--k", "7"], {}, 2,
     r"^error: eigengrasp k=7 out of range; valid: 1, 3, 9, 18, 36, 45$"),
    ("retarget-zero-epochs", [*RETARGET, "--hand", "allegro", "--epochs", "0"], {}, 2,
     r"error: argument --epochs: '0' is not a whole number of at least 1$"),
    ("grasp-unknown-hand", [*CLI, "grasp-check", "--hands", "nope"], {}, 2,
     rf"error: unknown hand 'nope'; {VALID_HANDS}$"),
    ("bench-envs-not-counts", [*CLI, "bench", "--envs", "8,abc", "--device", "cpu"], {}, 2,
     r"error: argument --envs: '8,abc' is not a comma-separated list of positive env counts$"),
    ("bench-unknown-object", [*CLI, "bench", "--envs", "4", "--object", "nope", "--device", "cpu"], {}, 2,
     r"error: unknown object 'nope'; valid: "),
    ("tables-missing-results", [*CLI, "tables", "--results", "{fx}/no_results"], {}, 1,
     r"^error: results folder .*no_results not found$"),
    ("publish-missing-file", [*CLI, "publish", "{fx}/missing.json"], {}, 1,
     r"^error: .*missing.json: no such file$"),
    ("demo-unknown-hand", [*CLI, "demo", "--hand", "nope"], {}, 1, rf"^error: unknown hand 'nope'; {VALID_HANDS}$"),
    ("demo-truncated-policy", [*CLI, "demo", "--policy", "{fx}/truncated.pt"], {}, 1,
     r"^error: checkpoint .*truncated.pt is corrupt or not a torch checkpoint: "),
]


def asset_copy(root: Path, replace: dict[str, Path | None], folders: tuple[str, ...] = ()) -> Path:
    """The asset root copied as symlinks, with each file of ``replace`` swapped for a copy of the given file (None:
    left out). The folders on the way to those files, and ``folders``, are real folders of symlinks, so that the
    paths a URDF gives relative to its own folder stay in the copy."""
    source = asset_root()

    def mirror(rel: Path) -> None:
        dest = root / rel
        if dest.is_symlink():
            dest.unlink()
        dest.mkdir(parents=True, exist_ok=True)
        for entry in (source / rel).iterdir():
            if not (dest / entry.name).exists():
                (dest / entry.name).symlink_to(entry)

    mirror(Path())
    wanted = [Path(f) for f in folders] + [Path(f).parent for f in replace]
    for folder in wanted:
        for depth in range(1, len(folder.parts) + 1):
            mirror(Path(*folder.parts[:depth]))
    for rel, new in replace.items():
        (root / rel).unlink()
        if new is not None:
            shutil.copy(new, root / rel)
    return root


@pytest.fixture(scope="module")
def fixture_files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Bad checkpoints, run folders and asset roots the rows name as ``{fx}``."""
    fx = tmp_path_factory.mktemp("bad-input")
    torch.save({"iter": 3, "actor_state_dict": {"w": torch.zeros(64, 64)}}, fx / "no_env.pt")
    (fx / "truncated.pt").write_bytes((fx / "no_env.pt").read_bytes()[:100])
    torch.save({"weights": torch.zeros(2)}, fx / "foreign.pt")
    (fx / "text.pt").write_text("not a checkpoint\n")
    (fx / "empty_run").mkdir()
    (fx / "empty_assets").mkdir()
    # A checkpoint of the TEACHER rows' env, but trained with another fall height.
    cfg = load_env_cfg(num_envs=4, hands=["allegro"], objects=["box"], device="cpu", fall_height=0.3)
    infos = {"env": settings_infos(cfg, load_scene_cfg())}
    (fx / "other_run").mkdir()
    torch.save({"iter": 3, "actor_state_dict": {}, "optimizer_state_dict": {}, "infos": infos},
               fx / "other_run" / "model_3.pt")
    broken = fx / "broken.urdf"
    broken.write_text("<robot name='rm65_allegro'><link name='base'></robot>\n")
    asset_copy(fx / "bad_urdf_assets", {"robots/urdf/rm65_allegro_right.urdf": broken})
    asset_copy(fx / "no_mesh_assets", {"robots/meshes/rm65/rm65_base_link.stl": None,
                                       "objects/ycb/025_mug/mesh.stl": None}, folders=("robots/urdf",))
    return fx


@pytest.fixture(scope="module")
def outcomes(fixture_files: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """Every row's run (``returncode``, ``stdout``, ``stderr``) by its id, each with its own ``CROSSDEX_OUT``."""
    work = tmp_path_factory.mktemp("bad-input-runs")
    jobs = [{"argv": [a.format(fx=fixture_files) for a in argv],
             "env": {"CROSSDEX_OUT": str(work / name), **{k: v.format(fx=fixture_files) for k, v in env.items()}}}
            for name, argv, env, _, _ in ROWS]
    (work / "jobs.json").write_text(json.dumps(jobs))
    subprocess.run([sys.executable, str(REPO_ROOT / "tests" / "cli_fork.py"), str(work / "jobs.json"),
                    str(work / "results.json")], check=True, timeout=600)
    return {row[0]: run for row, run in zip(ROWS, json.loads((work / "results.json").read_text()))}


def stderr_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip()]


@pytest.mark.parametrize("name, argv, env, status, pattern", ROWS, ids=[row[0] for row in ROWS])
def test_bad_input_ends_with_one_line_and_a_failing_status(outcomes: dict[str, dict], name: str, argv: list[str],
                                                           env: dict[str, str], status: int, pattern: str) -> None:
    run = outcomes[name]
    lines = stderr_lines(run["stderr"])
    assert "Traceback" not in run["stderr"], run["stderr"][-3000:]
    assert run["returncode"] == status, run["stderr"][-3000:]
    assert lines and re.search(pattern, lines[-1]), run["stderr"][-3000:]
    assert sum("error:" in line for line in lines) == 1, run["stderr"][-3000:]


def test_a_forked_row_ends_as_the_command_itself_does(outcomes: dict[str, dict], fixture_files: Path,
                                                      tmp_path: Path) -> None:
    """The table's runner (tests/cli_fork.py) against the installed ``crossdex`` of one row."""
    name, argv, *_ = next(row for row in ROWS if row[0] == "eval-foreign-checkpoint")
    crossdex = Path(sys.executable).parent / "crossdex"
    run = subprocess.run([str(crossdex), *[a.format(fx=fixture_files) for a in argv[len(CLI):]]], capture_output=True,
                         text=True, timeout=300, cwd=REPO_ROOT, env={**os.environ, "CROSSDEX_OUT": str(tmp_path)})
    forked = outcomes[name]
    assert run.returncode == forked["returncode"] == 1
    assert stderr_lines(run.stderr)[-1] == stderr_lines(forked["stderr"])[-1]


KILL_RUN = ["-m", "crossdex.cli", "teacher", "--object", "box", "--hands", "allegro", "--envs", "4",
            "--device", "cpu", "--no-record", "--eval-episodes", "1", "--eval-envs", "1", "--eval-hands", "train",
            "--eval-rules", "consecutive", "--eval-starts", "own", "--env", "episode_length=40", "--save-interval"]
ITERATIONS, SAVE_INTERVAL, KILLS = 10, 2, 2
RESUMED = re.compile(r"^resumed from (\S+) at iteration (\d+)$", re.M)
DONE = re.compile(r"Learning iteration (\d+)/\d+")


def newest_iteration(run_dir: Path) -> int:
    """The iteration of the newest checkpoint in ``run_dir`` (-1 without one)."""
    found = checkpoints_by_iteration(run_dir)
    return int(found[-1].stem.split("_")[1]) if found else -1


def last_done(log: Path, start: int) -> int:
    """The last iteration a run's log reports finished (``start - 1`` before any)."""
    return max((int(i) for i in DONE.findall(log.read_text())), default=start - 1)


@pytest.mark.slow
def test_training_killed_at_random_points_resumes_from_its_newest_checkpoint(tmp_path: Path) -> None:
    """SIGKILL a teacher ``KILLS`` times, each at a random moment of a random iteration, and resume it: each resume
    starts after the newest checkpoint, which is at most one save interval behind the iterations done; every
    checkpoint loads, all belong to one run, and the last resume finishes the run."""
    rng = random.Random(7)
    run_dir = tmp_path / "run"
    env = {**os.environ, "CROSSDEX_OUT": str(tmp_path / "out"), "PYTHONUNBUFFERED": "1"}
    argv = [sys.executable, *KILL_RUN, str(SAVE_INTERVAL), "--iters", str(ITERATIONS), "--run-dir", str(run_dir)]
    start, newest = 0, None  # where the next attempt must start, and from which checkpoint
    for attempt in range(KILLS + 1):
        log = tmp_path / f"attempt{attempt}.log"
        with open(log, "w") as out:
            proc = subprocess.Popen([*argv, *(["--resume"] if attempt else [])], stdout=out, stderr=subprocess.STDOUT,
                                    cwd=REPO_ROOT, env=env)
        try:
            if attempt == KILLS:
                assert proc.wait(timeout=300) == 0, log.read_text()[-3000:]
            else:
                # a random iteration (after 1: by then the first run has saved model_0), >= 2 before the end
                target = min(max(start + rng.randrange(2 * SAVE_INTERVAL), 1), ITERATIONS - 3)
                deadline = time.time() + 300
                while last_done(log, start) < target and proc.poll() is None and time.time() < deadline:
                    time.sleep(0.05)
                time.sleep(rng.uniform(0.0, 1.0))  # within an iteration, a save, or between them
                assert proc.poll() is None, f"the run ended before it was killed:\n{log.read_text()[-3000:]}"
                proc.send_signal(signal.SIGKILL)
                proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        text = log.read_text()
        if attempt:
            assert RESUMED.findall(text) == [(str(newest), str(start))], text[-3000:]
        if attempt < KILLS:
            done = last_done(log, start)
            newest = checkpoints_by_iteration(run_dir)[-1]
            assert done - newest_iteration(run_dir) <= SAVE_INTERVAL, (done, newest)
            start = newest_iteration(run_dir) + 1
    loaded = [load_checkpoint(p) for p in checkpoints_by_iteration(run_dir)]  # a corrupt file would raise
    assert loaded[-1]["iter"] == ITERATIONS - 1
    assert len({c["infos"]["run_id"] for c in loaded}) == 1
