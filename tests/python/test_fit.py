"""fit / fit_batch from numpy: the results equal the CLI's for the same input, bit for bit (the
same C++ runs behind both), and the batch equals one fit at a time whatever the thread count."""

import json
import numpy as np
import pytest

import handfit
from conftest import spins_while, markers_json, noisy_markers, read_jsonl, run_cli, without_times, write_json

K_EXACT_TOL_RAD = 1e-6  # `exact` on noise-free markers (the C++ tests use 0.1 deg; it reaches ~1e-9)


def by_name(points, names):
    """(n, 3) rows of a JSON object {name: [x, y, z]} in `names` order."""
    return np.array([points[n] for n in names])


def test_exact_fit_recovers_a_noise_free_pose(model, fitter):
    pose = model.sample_pose(seed=21)
    pose[:6] = [5.0, -3.0, 400.0, 0.3, -0.2, 1.0]
    result = handfit.fit(model.marker_sites(pose), method="exact")
    assert result.status == "ok", result.message
    assert result.pose.shape == (27,) and result.pose.dtype == np.float64
    np.testing.assert_allclose(result.pose, pose, atol=K_EXACT_TOL_RAD * 400)  # translation: mm
    np.testing.assert_allclose(result.pose[3:], pose[3:], atol=K_EXACT_TOL_RAD)
    np.testing.assert_allclose(result.keypoints_mm, model.keypoints(pose), atol=1e-3)
    assert result.fitted_markers_mm.shape == (7, 3) and result.tip_distance_mm.shape == (5,)
    assert result.error_rate < 1e-6
    assert set(result.time_us) == {"wrist", "fingers", "thumb", "refine", "total"}
    assert len(result.error_rate_per_step) == len(result.step_names) > 0
    np.testing.assert_allclose(result.world_from_wrist[:3, 3], pose[:3], atol=1e-6)


@pytest.mark.parametrize("method", handfit.METHODS)
def test_fit_equals_the_cli(model, tmp_path, method):
    markers = noisy_markers(model, model.gesture("three"), sigma_mm=2.0, seed=4)
    path = write_json(tmp_path / "m.json", markers_json(markers))
    run_cli("fit", "--hand-scale", "model", "--markers", path, "--method", method, "--out", tmp_path / "o.json")
    cli = json.loads((tmp_path / "o.json").read_text())
    result = handfit.fit(markers, method=method)
    assert without_times(result.to_json()) == without_times(cli)
    np.testing.assert_array_equal(result.keypoints_mm, by_name(cli["keypoints_mm"], handfit.KEYPOINT_NAMES))
    np.testing.assert_array_equal(result.fitted_markers_mm, by_name(cli["fitted_markers_mm"], handfit.MARKER_NAMES))


def test_missing_marker_is_a_nan_row_like_the_clis_null(model, tmp_path):
    markers = model.marker_sites(model.gesture("point"))
    markers[handfit.MARKER_NAMES.index("ring")] = np.nan
    path = write_json(tmp_path / "m.json", markers_json(markers))
    run_cli("fit", "--method", "exact", "--hand-scale", "model", "--markers", path, "--out", tmp_path / "o.json")
    cli = json.loads((tmp_path / "o.json").read_text())
    result = handfit.fit(markers)
    assert result.status == "partial" and not result.tip_measured[3]
    assert without_times(result.to_json()) == without_times(cli)


def test_hand_scale_and_finger_prior_equal_the_cli(model, tmp_path):
    big = handfit.HandModel(hand_scale=1.1)
    markers = noisy_markers(big, big.gesture("fist"), sigma_mm=3.0, seed=9)
    path = write_json(tmp_path / "m.json", markers_json(markers))
    run_cli("fit", "--markers", path, "--method", "refined", "--hand-scale", "auto", "--out", tmp_path / "a.json")
    auto = handfit.fit(markers, method="refined", hand_scale="auto")
    assert without_times(auto.to_json()) == without_times(json.loads((tmp_path / "a.json").read_text()))
    clean = handfit.fit(big.marker_sites(big.gesture("fist")), method="refined", hand_scale="auto")
    assert clean.hand_scale == pytest.approx(1.1, abs=1e-9)  # noise-free markers give the scale back
    run_cli("fit", "--hand-scale", "model", "--markers", path, "--method", "refined", "--finger-prior", "gestures", "--marker-noise-mm", 3,
            "--out", tmp_path / "p.json")
    prior = handfit.fit(markers, method="refined", finger_prior="gestures", marker_noise_mm=3.0)
    assert prior.prior_used
    assert without_times(prior.to_json()) == without_times(json.loads((tmp_path / "p.json").read_text()))


def test_rays_are_fitted_as_the_cli_fits_them(model, tmp_path):
    pose = model.gesture("open")
    markers = model.marker_sites(pose) + np.array([0.0, 0.0, 500.0])
    rays = np.full((7, 2, 3), np.nan)
    ring = handfit.MARKER_NAMES.index("ring")
    rays[ring] = [[0.0, 0.0, 0.0], markers[ring] / np.linalg.norm(markers[ring])]
    markers[ring] = np.nan
    path = write_json(tmp_path / "m.json", markers_json(markers, rays))
    run_cli("fit", "--hand-scale", "model", "--markers", path, "--method", "refined", "--out", tmp_path / "o.json")
    result = handfit.fit(markers, rays=rays, method="refined")
    assert result.fitted_to_ray[ring]
    assert without_times(result.to_json()) == without_times(json.loads((tmp_path / "o.json").read_text()))


def _batch_markers(model, n, seed):
    rng = np.random.default_rng(seed)
    poses = np.stack([model.sample_pose(seed=seed * 1000 + i) for i in range(n)])
    markers = model.marker_sites(poses) + rng.normal(0.0, 1.5, size=(n, 7, 3))
    markers[3, handfit.MARKER_NAMES.index("little")] = np.nan  # one partial set
    return markers


def test_batch_equals_single_fits_and_the_cli_batch(model, fitter, tmp_path):
    markers = _batch_markers(model, 40, seed=2)
    one = fitter.fit_batch(markers, method="refined", threads=1)
    two = fitter.fit_batch(markers, method="refined", threads=2)
    assert len(one) == 40 and one.pose.shape == (40, 27) and one.keypoints_mm.shape == (40, 21, 3)
    for field in ("status", "pose", "keypoints_mm", "fitted_markers_mm", "tip_distance_mm", "error_rate",
                  "hand_scale", "iterations", "converged"):
        np.testing.assert_array_equal(getattr(one, field), getattr(two, field), err_msg=field)
    assert one.messages == two.messages
    for i in (0, 3, 39):
        single = fitter.fit(markers[i], method="refined")
        np.testing.assert_array_equal(one.pose[i], single.pose)
        assert handfit.STATUS_NAMES[one.status[i]] == single.status and one.messages[i] == single.message
    assert handfit.STATUS_NAMES[one.status[3]] == "partial"

    lines = tmp_path / "batch.jsonl"
    lines.write_text("".join(json.dumps(markers_json(m)) + "\n" for m in markers))
    run_cli("fit", "--hand-scale", "model", "--markers", lines, "--method", "refined", "--out", tmp_path / "out.jsonl")
    cli = read_jsonl(tmp_path / "out.jsonl")
    assert len(cli) == 40
    for i, record in enumerate(cli):
        np.testing.assert_array_equal(one.keypoints_mm[i], by_name(record["keypoints_mm"], handfit.KEYPOINT_NAMES),
                                      err_msg=str(i))
        assert handfit.STATUS_NAMES[one.status[i]] == record["status"] and one.messages[i] == record["message"]
        assert one.error_rate[i] == record["error_rate"] and one.iterations[i] == record["iterations"]


def test_batch_releases_the_gil(model, fitter):
    """While fit_batch runs in a thread, Python code keeps running in this one."""
    markers = np.repeat(_batch_markers(model, 50, seed=3), 200, axis=0)  # 10 000 sets, ~0.3 s
    assert spins_while(lambda: fitter.fit_batch(markers, method="exact", threads=1)) > 0.2


def test_batch_of_zero_sets(fitter):
    empty = fitter.fit_batch(np.zeros((0, 7, 3)))
    assert len(empty) == 0 and empty.pose.shape == (0, 27)
