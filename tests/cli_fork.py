"""Run many command lines as ``python -m MODULE ...`` (``-m crossdex.cli SUB ...``: ``crossdex SUB ...``) or
``python tools/X.py ...`` would, each in its own forked
process of one interpreter that imported the commands' modules once (a command's imports take seconds; a bad
input fails in well under one).

    python tests/cli_fork.py JOBS.json RESULTS.json

``JOBS.json``: a list of ``{"argv": ["-m", "crossdex.cli", "eval", "--ckpt", ...] or ["tools/x.py", ...],
"env": {VAR: value}}``. Each child sets its environment variables, runs the command as ``__main__`` with stdin
from /dev/null and its own stdout and stderr, and exits as the interpreter would: ``SystemExit`` with its code
(a message is printed and gives 1), any other exception with a traceback and 1. ``RESULTS.json``: per job
``returncode``, ``stdout``, ``stderr`` and ``seconds`` (a child running past ``timeout`` is killed: -9).
"""

from __future__ import annotations

import importlib
import json
import os
import runpy
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 60.0


def preload(argv: list[str]) -> None:
    """Import what the command imports (a tool's module-level code is its imports and definitions)."""
    if argv[:2] == ["-m", "crossdex.cli"]:
        importlib.import_module("crossdex.cli").command_module(argv[2])  # the subcommand's module and its library
    elif argv[0] == "-m":
        importlib.import_module(argv[1])
    else:
        sys.path.insert(0, str((REPO_ROOT / argv[0]).parent))
        runpy.run_path(str(REPO_ROOT / argv[0]), run_name="preload")
        sys.path.pop(0)


def exit_status(exc: BaseException | None) -> int:
    """The interpreter's exit status for a program that ended with ``exc`` (printing what it would print)."""
    if exc is None:
        return 0
    if isinstance(exc, SystemExit):
        if exc.code is None:
            return 0
        if isinstance(exc.code, int):
            return exc.code
        print(exc.code, file=sys.stderr)
        return 1
    traceback.print_exception(exc)
    return 1


def child(argv: list[str], env: dict[str, str], out: Path, err: Path) -> None:
    """In the forked process: run ``argv`` as ``__main__`` and exit; never returns."""
    status = 1
    try:
        os.environ.update(env)
        os.chdir(REPO_ROOT)
        for fd, path, mode in ((0, os.devnull, os.O_RDONLY), (1, out, os.O_WRONLY), (2, err, os.O_WRONLY)):
            os.dup2(os.open(path, mode), fd)
        error: BaseException | None = None
        try:
            if argv[0] == "-m":
                sys.argv = [argv[1], *argv[2:]]
                runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
            else:
                script = str(REPO_ROOT / argv[0])
                sys.argv = [script, *argv[1:]]
                sys.path.insert(0, str(Path(script).parent))
                runpy.run_path(script, run_name="__main__")
        except BaseException as exc:  # noqa: BLE001  (the interpreter's own top level)
            error = exc
        status = exit_status(error)
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(status)


def run_job(argv: list[str], env: dict[str, str], tmp: Path, index: int, timeout: float = TIMEOUT_S) -> dict:
    out, err = tmp / f"{index}.out", tmp / f"{index}.err"
    out.touch()
    err.touch()
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        child(argv, env, out, err)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.perf_counter() - t0 > timeout:
            os.kill(pid, signal.SIGKILL)
            _, status = os.waitpid(pid, 0)
            break
        time.sleep(0.01)
    return {"argv": argv, "returncode": os.waitstatus_to_exitcode(status), "stdout": out.read_text(),
            "stderr": err.read_text(), "seconds": round(time.perf_counter() - t0, 3)}


def main(jobs_path: str, results_path: str) -> None:
    jobs = json.loads(Path(jobs_path).read_text())
    seen = set()
    for job in jobs:  # import once, before any child exists
        key = tuple(job["argv"][:3]) if job["argv"][0] == "-m" else (job["argv"][0],)
        if key not in seen:
            seen.add(key)
            preload(job["argv"])
    with tempfile.TemporaryDirectory(prefix="cli-fork-") as tmp:
        results = [run_job(job["argv"], job.get("env", {}), Path(tmp), i) for i, job in enumerate(jobs)]
    Path(results_path).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main(*sys.argv[1:])
