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
