"""The scripts in examples/ run as documented and produce what they say."""

import json
import os
import re
import subprocess
import sys

import pytest

from conftest import read_jsonl, run_cli

EXAMPLES = os.environ.get("HANDFIT_EXAMPLES") or os.path.join(os.path.dirname(__file__), "..", "..", "examples")


def _run(script, *args, cwd):
    proc = subprocess.run([sys.executable, os.path.join(EXAMPLES, script), *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_fit_sequence_records_and_tracks(gl, tmp_path):
    out = _run("fit_sequence.py", "--frames", 6, "--smooth-lag", 2, "--out", "fits.jsonl", cwd=tmp_path)
    fits = read_jsonl(tmp_path / "fits.jsonl")
    assert [f["line"] for f in fits] == list(range(1, 7))
    assert all(f["status"] in ("ok", "clamped", "partial") for f in fits)
    errors = [float(m) for m in re.findall(r"keypoint error mean\s+([\d.]+) mm", out)]
    assert len(errors) == 6 and max(errors) < 10.0, out  # rendered, detected, tracked: a few mm
    # The recorded frames are `handfit detect` lines: the CLI tracks the same file.
    run_cli("fit", "--hand-scale", "model", "--markers", tmp_path / "frames.jsonl", "--method", "refined", "--track",
            "--marker-noise-mm", 1, "--smooth-lag", 2, "--out", tmp_path / "cli.jsonl")
    cli = read_jsonl(tmp_path / "cli.jsonl")
    assert [c["keypoints_mm"] for c in cli] == [f["keypoints_mm"] for f in fits]


def test_error_histogram_plots(tmp_path):
    out = _run("error_histogram.py", "--count", 200, "--noise-mm", 5, "--out", "e.png", cwd=tmp_path)
    png = (tmp_path / "e.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    rows = [l.split() for l in (tmp_path / "e.dat").read_text().splitlines() if not l.startswith("#")]
    assert len(rows) == 40 and all(len(r) == 3 for r in rows)
    for column in (1, 2):
        assert abs(sum(float(r[column]) for r in rows) - 1.0) < 0.05  # fractions of the fits (p99 cut)
    medians = dict(re.findall(r"(\w+): median ([\d.]+) deg", out))
    assert float(medians["refined"]) < float(medians["exact"])  # refined is the better fit on noisy markers


def test_iterate_dataset(gl, tmp_path):
    run_cli("dataset", "--count", 5, "--out", tmp_path / "d", "--seed", 3)
    out = _run("iterate_dataset.py", tmp_path / "d", "--batch-size", 2, "--workers", 2, cwd=tmp_path)
    steps = re.findall(r"step (\d+): batch \((\d+), 480, 640, 3\)", out)
    assert [(int(s), int(b)) for s, b in steps] == [(0, 2), (1, 2), (2, 1)]
    assert "5 samples" in out


def test_readme_example_runs(gl, tmp_path):
    readme = open(os.path.join(EXAMPLES, "..", "README.md"), encoding="utf-8").read()
    section = readme[readme.index("## Python"):]
    code = section[section.index("```python\n") + len("```python\n"):section.index("```\n", section.index("```python"))]
    run_cli("dataset", "--count", 2, "--out", tmp_path / "data" / "hands", "--seed", 1)
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("ok ") or lines[0].startswith("clamped "), lines
    assert lines[1:] == ["(480, 640, 3) (21, 3)"] * 2
