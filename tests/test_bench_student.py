"""tools/bench_student.py writes a student_bench result per layout and precision (a smoke test, no timing asserted)."""

from __future__ import annotations

import json

import pytest
from conftest import load_tool


def test_bench_student_writes_one_row_per_variant(tmp_path):
    out = load_tool("bench_student").main(["--device", "cpu", "--batch", "4", "--steps", "1", "--points", "16",
                                           "--envs", "16", "--results-dir", str(tmp_path)])
    record = json.loads(out["result_path"].read_text())
    assert record["kind"] == "student_bench" and record["device"] == "cpu"
    rows = record["metrics"]["variants"]
    assert [(r["layout"], r["precision"]) for r in rows] == [("per_point", "highest"), ("per_point", "high"),
                                                              ("pool_first", "highest"), ("pool_first", "high")]
    assert all(r["update_samples_per_s"] > 0 and r["inference_samples_per_s"] > 0 for r in rows)


def test_bench_student_refuses_an_unknown_layout(tmp_path, capsys):
    with pytest.raises(SystemExit):
        load_tool("bench_student").main(["--device", "cpu", "--layouts", "per_point,pointnet2",
                                         "--results-dir", str(tmp_path)])
    assert "'pointnet2' is not one of per_point, pool_first" in capsys.readouterr().err
