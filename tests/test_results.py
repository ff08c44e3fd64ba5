"""Result files name the code they ran: the checkout's commit, or ``CROSSDEX_COMMIT`` on a copied tree."""

from __future__ import annotations

import re

from crossdex.results import git_commit


def test_commit_is_the_checkout_head_unless_crossdex_commit_names_it(monkeypatch):
    monkeypatch.delenv("CROSSDEX_COMMIT", raising=False)
    assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?|none", git_commit())
    monkeypatch.setenv("CROSSDEX_COMMIT", "fcd8e89")
    assert git_commit() == "fcd8e89"  # a device copy may sit inside an unrelated checkout: the named commit wins
