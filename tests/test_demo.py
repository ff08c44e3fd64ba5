"""The README's first command: ``crossdex demo`` in a fresh process writes a result JSON and a rendered image into the
local output root, and leaves the checkout as it was."""

from __future__ import annotations

import ctypes.util
import json
import os
import subprocess
import sys
from pathlib import Path

from conftest import checkout_status
from PIL import Image


CROSSDEX = str(Path(sys.executable).parent / "crossdex")  # the console script


def test_demo_lifts_the_mug_and_writes_result_and_strip_locally(tmp_path):
    """The scripted grasp (the demo without a teacher) lifts the mug through Shadow's shipped retarget net."""
    before = checkout_status()
    run = subprocess.run([CROSSDEX, "demo", "--policy", "scripted"],
                         capture_output=True, text=True, timeout=900, env={**os.environ, "CROSSDEX_OUT": str(tmp_path)})
    assert run.returncode == 0, run.stderr[-2000:]
    assert checkout_status() == before
    [result] = (tmp_path / "results").glob("demo-shadow-025_mug-*.json")
    m = json.loads(result.read_text())["metrics"]
    assert m["driver"] == "scripted grasp" and m["retarget"] == "RetargetNet", m
    assert m["lifted"] and m["longest_lift_steps"] >= 30 and len(m["frame_steps"]) == 5, m
    if ctypes.util.find_library("EGL") is None and not os.environ.get("DISPLAY"):  # no OpenGL: said, not hidden
        assert m["image"] is None and "image skipped" in run.stdout
        return
    image = tmp_path / "img" / "demo.png"
    assert m["image"] == str(image), run.stdout[-2000:]
    pixels = Image.open(image).convert("RGB")
    assert pixels.size == (5 * 320, 240) and len(set(pixels.getdata())) > 50  # a real picture, not a blank frame


def test_demo_refuses_a_missing_policy_in_one_line(tmp_path):
    run = subprocess.run([CROSSDEX, "demo", "--policy", str(tmp_path / "no.pt")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode != 0 and run.stderr.strip().splitlines() == [
        f"error: --policy {tmp_path / 'no.pt'}: no such file (give a teacher checkpoint, 'scripted' or 'auto')"]


def test_demo_drives_the_hand_with_the_shipped_mug_teacher(tmp_path):
    """By default the demo uses the teacher that models/ ships for the mug, and it lifts the mug with Shadow."""
    run = subprocess.run([CROSSDEX, "demo", "--frames", "2"],
                         capture_output=True, text=True, timeout=900, env={**os.environ, "CROSSDEX_OUT": str(tmp_path)})
    assert run.returncode == 0, run.stderr[-2000:]
    [result] = (tmp_path / "results").glob("demo-shadow-025_mug-*.json")
    m = json.loads(result.read_text())["metrics"]
    assert m["driver"] == "models/teacher-025_mug.pt" and m["lifted"] and m["longest_lift_steps"] >= 30, m
