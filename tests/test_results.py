"""Result files name the code they ran: the checkout's commit, or ``CROSSDEX_COMMIT`` on a copied tree."""

from __future__ import annotations

import re

from crossdex.results import git_commit


def test_commit_is_the_checkout_head_unless_crossdex_commit_names_it(monkeypatch):
    monkeypatch.delenv("CROSSDEX_COMMIT", raising=False)
    assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?|none", git_commit())
    monkeypatch.setenv("CROSSDEX_COMMIT", "fcd8e89")
    assert git_commit() == "fcd8e89"  # a device copy may sit inside an unrelated checkout: the named commit wins


def test_result_files_name_the_commit_the_process_started_with(monkeypatch, tmp_path):
    import json

    from crossdex import results

    monkeypatch.setenv("CROSSDEX_COMMIT", "0000000-later")  # as if HEAD moved while the run was going
    path = results.write_result("teacher_eval", "x", {}, {}, device="cpu", wall_s=1.0, out_dir=tmp_path)
    assert json.loads(path.read_text())["commit"] == results.COMMIT_AT_START != "0000000-later"


def test_results_written_in_the_same_second_keep_both(monkeypatch, tmp_path):
    import datetime as dt
    import json

    from crossdex import results

    moment = dt.datetime(2026, 12, 18, 7, 57, 59, tzinfo=dt.timezone.utc)

    class Frozen(dt.datetime):
        @classmethod
        def now(cls, tz=None):
            return moment

    monkeypatch.setattr(results.dt, "datetime", Frozen)
    paths = [results.write_result("grasp_start_eval", "x", {"n": n}, {}, device="cpu", wall_s=1.0, out_dir=tmp_path)
             for n in range(3)]
    assert [p.name for p in paths] == ["grasp_start_eval-x-20261218T075759.json",
                                       "grasp_start_eval-x-20261218T075759-2.json",
                                       "grasp_start_eval-x-20261218T075759-3.json"]
    assert [json.loads(p.read_text())["metrics"]["n"] for p in paths] == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)  # no temporary file left
