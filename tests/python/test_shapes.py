"""Hand shapes, hand files, left hands and subject calibration from Python, against the CLI."""

import json

import numpy as np
import pytest

import handfit
from conftest import run_cli


def test_default_shape_is_the_default_hand_file(tmp_path):
    shape = handfit.HandShape()
    assert len(handfit.SHAPE_DIM_NAMES) == 49 and shape.vector.shape == (49,)
    path = tmp_path / "default.json"
    shape.save(str(path), name="default")
    assert handfit.HandShape.load(str(path)) == shape
    assert handfit.HandShape.from_vector(shape.vector) == shape
    np.testing.assert_array_equal(handfit.HandModel(shape=shape).keypoints(handfit.HandModel().gesture("fist")),
                                  handfit.HandModel().keypoints(handfit.HandModel().gesture("fist")))


def test_sampled_shape_equals_the_cli_draw(tmp_path):
    path = tmp_path / "hand.json"
    run_cli("hand", "sample", "--seed", 5, "--hand", "left", "--out", path)
    assert handfit.HandShape.load(str(path)) == handfit.HandShape.sample(5)
    assert handfit.read_hand_side(str(path)) == "left"
    model = handfit.HandModel(shape=str(path), hand="left")
    assert model.hand == "left" and model.shape == handfit.HandShape.sample(5)
    assert handfit.HandShape.sample(5) != handfit.HandShape.sample(6)


def test_left_hand_is_the_mirror_image_and_fits_as_one():
    right, left = handfit.HandModel(), handfit.HandModel(hand="left")
    assert right.hand == "right" and left.hand == "left"
    pose = right.gesture("three")
    pose[:6] = 0.0
    # The same finger angles at the identity wrist: the left hand's points are the right's with z
    # negated (the mirror of docs/conventions.md, "Left hands").
    np.testing.assert_allclose(left.keypoints(pose), right.keypoints(pose) * np.array([1, 1, -1]), atol=1e-9)
    pose[:6] = [10.0, -20.0, 450.0, 0.3, -0.2, 0.1]
    markers = left.marker_sites(pose)
    result = handfit.Fitter(left).fit(markers, method="refined")
    assert result.hand == "left" and result.status == "ok", result.message
    np.testing.assert_allclose(result.fitted_markers_mm, markers, atol=1e-3)
    np.testing.assert_allclose(result.keypoints_mm, left.keypoints(pose), atol=0.05)


def test_bad_shapes_name_the_field(tmp_path):
    vector = handfit.HandShape().vector.copy()
    vector[0] = -3.0
    with pytest.raises(ValueError, match="thumb"):
        handfit.HandShape.from_vector(vector)
    with pytest.raises(ValueError, match="left|right"):
        handfit.HandModel(hand="middle")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "handfit.hand/1"}))
    with pytest.raises(ValueError):
        handfit.HandShape.load(str(bad))
    with pytest.raises(TypeError):
        handfit.HandModel(shape=3)


def read_marker_lines(path):
    """(N, 7, 3) frames of a marker-set JSONL file, NaN for a missing marker."""
    frames = []
    for line in path.read_text().splitlines():
        markers = json.loads(line)["markers"]
        frames.append([markers[n] if markers.get(n) is not None else [np.nan] * 3 for n in handfit.MARKER_NAMES])
    return np.array(frames)


def test_calibration_from_a_range_of_motion_beats_the_default_hand(tmp_path):
    """The sampled hand's range of motion through the CLI, calibrated in Python: the calibrated hand's
    fit of a new pose comes closer to the truth than the default hand's (docs/hands.md)."""
    hand, rom = tmp_path / "hand.json", tmp_path / "rom.jsonl"
    run_cli("hand", "sample", "--seed", 5, "--out", hand)
    run_cli("pose", "--hand-model", hand, "--range-of-motion", 120, "--seed", 3, "--markers-out", rom)
    frames = read_marker_lines(rom)
    result = handfit.calibrate_hand(frames, marker_noise_mm=0.2)
    assert result.frames_used == 120 and result.poses.shape == (120, 27)
    assert result.rms_marker_residual_mm < 0.1
    assert {d["name"] for d in result.dimensions} >= {"site.palm.x_mm", "index.proximal_mm"}

    truth = handfit.HandModel(shape=handfit.HandShape.load(str(hand)))
    pose = truth.gesture("three")
    markers, keypoints = truth.marker_sites(pose), truth.keypoints(pose)
    errors = {}
    for name, model in (("calibrated", handfit.HandModel(shape=result.shape)), ("default", handfit.HandModel())):
        fit = handfit.Fitter(model).fit(markers, method="refined")
        errors[name] = np.linalg.norm(fit.keypoints_mm - keypoints, axis=1).mean()
    assert errors["calibrated"] < 1.5 and errors["calibrated"] < 0.5 * errors["default"], errors

    with pytest.raises(ValueError, match="frames"):
        handfit.calibrate_hand(np.array(frames[:5]))


def test_calibrate_hand_takes_the_flat_hold_as_the_cli_does(tmp_path):
    """flat_frames is handfit calibrate --flat-frames and outlier_sd --outlier-sd: the same shape from the
    same frames, one that differs from the calibration not told of the hold; more flat frames than
    frames and a negative outlier scale are refused."""
    hand, rom, cli_hand = tmp_path / "hand.json", tmp_path / "rom.jsonl", tmp_path / "calibrated.json"
    run_cli("hand", "sample", "--seed", 6, "--out", hand)
    run_cli("pose", "--hand-model", hand, "--range-of-motion", 60, "--flat-frames", 10, "--seed", 4,
            "--markers-out", rom)
    run_cli("calibrate", "--markers", rom, "--flat-frames", 10, "--marker-noise-mm", 0.5, "--out", cli_hand)
    frames = read_marker_lines(rom)
    held = handfit.calibrate_hand(frames, marker_noise_mm=0.5, flat_frames=10)
    assert held.converged, held.solver_message
    want = handfit.HandShape.load(str(cli_hand)).vector
    np.testing.assert_allclose(held.shape.vector, want, rtol=0, atol=1e-9)
    untold = handfit.calibrate_hand(frames, marker_noise_mm=0.5)
    assert np.abs(untold.shape.vector - want).max() > 1e-3
    with pytest.raises(ValueError, match="61 flat-hand frames asked for, but the sequence has only 60"):
        handfit.calibrate_hand(frames, flat_frames=61)
    with pytest.raises(ValueError, match="flat_frames -1 < 0"):
        handfit.calibrate_hand(frames, flat_frames=-1)
    plain_hand = tmp_path / "plain.json"
    run_cli("calibrate", "--markers", rom, "--flat-frames", 10, "--marker-noise-mm", 0.5, "--outlier-sd", 0,
            "--out", plain_hand)
    plain = handfit.calibrate_hand(frames, marker_noise_mm=0.5, flat_frames=10, outlier_sd=0)
    np.testing.assert_allclose(plain.shape.vector, handfit.HandShape.load(str(plain_hand)).vector, rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="outlier_sd -2 outside"):
        handfit.calibrate_hand(frames, outlier_sd=-2)


def test_hand_text_beyond_doubles_range_names_the_context():
    """1e999 is valid JSON syntax the JSON library refuses as out of range: the message is ours."""
    text = '{"format": "handfit.hand/1", "shape": {"palm_width_mm": 1e999}}'
    with pytest.raises(ValueError, match=r"^my hand: not JSON \(number overflow parsing '1e999'\)$"):
        handfit.HandShape.parse(text, "my hand")
    with pytest.raises(ValueError, match=r"^hand file: not JSON \(parse error at line 1, column 2: syntax error"):
        handfit.HandShape.parse("{")
