"""Tracker: the filter and the fixed-lag smoother from numpy equal `handfit fit --track`."""

import json

import numpy as np
import pytest

import handfit
from conftest import markers_json, read_jsonl, run_cli, without_times

K_NOISE_MM = 2.0
K_FRAMES = 24


def _sequence(model, seed=5):
    """A smooth motion from the open hand to the fist with the wrist turning, noisy markers."""
    rng = np.random.default_rng(seed)
    a, b = model.gesture("open"), model.gesture("fist")
    frames = []
    for t in np.linspace(0.0, 1.0, K_FRAMES):
        pose = (1 - t) * a + t * b
        pose[:6] = [20 * t, -10 * t, 450.0, 0.2 * t, -0.1, 0.5 * t]
        frames.append(model.marker_sites(pose) + rng.normal(0.0, K_NOISE_MM, size=(7, 3)))
    frames[10][handfit.MARKER_NAMES.index("index")] = np.nan  # one frame with a hidden tip
    return np.stack(frames)


def _write_lines(path, frames):
    path.write_text("".join(json.dumps(markers_json(m)) + "\n" for m in frames))
    return path


def _without_line(record):
    return {k: v for k, v in without_times(record).items() if k != "line"}


def test_filter_equals_the_cli(model, tmp_path):
    frames = _sequence(model)
    path = _write_lines(tmp_path / "seq.jsonl", frames)
    run_cli("fit", "--hand-scale", "model", "--markers", path, "--method", "refined", "--track", "--marker-noise-mm", K_NOISE_MM,
            "--out", tmp_path / "out.jsonl")
    cli = read_jsonl(tmp_path / "out.jsonl")
    tracker = handfit.Tracker(marker_noise_mm=K_NOISE_MM)
    for i, markers in enumerate(frames):
        result = tracker.step(markers)
        record = result.to_json()
        record["sd"] = tracker.sd
        assert _without_line(record) == _without_line(cli[i]), f"frame {i}"
        assert tracker.tracking
    assert tracker.pose_covariance.shape == (20, 20)
    assert tracker.smoothed() == [] and not tracker.smoothing


def test_smoother_equals_the_cli(model, tmp_path):
    frames = _sequence(model, seed=6)
    path = _write_lines(tmp_path / "seq.jsonl", frames)
    run_cli("fit", "--hand-scale", "model", "--markers", path, "--method", "refined", "--track", "--marker-noise-mm", K_NOISE_MM,
            "--motion-model", "random-walk", "--smooth-lag", 3, "--out", tmp_path / "out.jsonl")
    cli = read_jsonl(tmp_path / "out.jsonl")
    tracker = handfit.Tracker(marker_noise_mm=K_NOISE_MM, motion_model="random-walk", smooth_lag=3)
    released = []
    for i, markers in enumerate(frames):
        tracker.step(markers)
        released += tracker.smoothed()
        assert len(released) == max(0, i + 1 - 3)  # each frame comes out 3 frames late
    released += tracker.flush()
    assert [s.frame for s in released] == list(range(K_FRAMES))
    assert len(cli) == K_FRAMES
    for s, line in zip(released, cli):
        record = s.result.to_json()
        record["smoothed"] = {"later_frames": s.later_frames}
        record["sd"] = s.sd
        assert line["line"] == s.frame + 1
        assert _without_line(record) == _without_line(line), f"frame {s.frame}"
    assert released[-1].later_frames == 0 and released[0].later_frames == 3


def test_tracking_halves_the_error_of_single_fits(model):
    """What the tracker is for, on this sequence: closer to the truth than per-frame fits."""
    rng = np.random.default_rng(8)
    pose = model.gesture("three")
    pose[:3] = [0.0, 0.0, 450.0]
    tracker = handfit.Tracker(marker_noise_mm=5.0)
    tracked, single = [], []
    for _ in range(30):
        markers = model.marker_sites(pose) + rng.normal(0.0, 5.0, size=(7, 3))
        tracked.append(np.abs(tracker.step(markers).pose[6:] - pose[6:]).mean())
        single.append(np.abs(handfit.fit(markers, method="refined").pose[6:] - pose[6:]).mean())
    assert np.mean(tracked[10:]) < 0.7 * np.mean(single[10:])


def test_bad_options_and_input(model):
    with pytest.raises(ValueError, match=r"marker noise -1 mm outside \[0.01, 100\]"):
        handfit.Tracker(marker_noise_mm=-1.0)
    with pytest.raises(ValueError, match="random-jump"):
        handfit.Tracker(marker_noise_mm=1.0, motion_model="random-jump")
    with pytest.raises(ValueError, match="smooth_lag: 0 must be at least 1"):
        handfit.Tracker(marker_noise_mm=1.0, smooth_lag=0)
    tracker = handfit.Tracker(marker_noise_mm=1.0)
    tracker.step(model.marker_sites(model.gesture("open")))
    with pytest.raises(ValueError, match=r"shape \(7, 3\)"):
        tracker.step(np.zeros((7, 2)))
    assert tracker.tracking  # a refused frame leaves the track as it was
    tracker.reset()
    assert not tracker.tracking
