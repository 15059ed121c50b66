"""Calibration files in the OpenCV names, and detect() on rendered pixels, equal to `handfit detect`."""

import json

import numpy as np
import pytest

import handfit
from conftest import run_cli, without_times

K_MARKER_TOL_MM = 1.0  # triangulated sphere centre vs the truth, default scene (docs/vision.md: ~0.1 mm)


def _calibration():
    return handfit.Calibration(
        camera_matrix1=[[800, 0, 330], [0, 810, 250], [0, 0, 1]],
        dist_coeffs1=[-0.1, 0.01, 0.001, -0.002, 0.0],
        camera_matrix2=[[790, 0, 320], [0, 795, 240], [0, 0, 1]],
        dist_coeffs2=[0.05, 0.0, 0.0, 0.0],
        R=[[np.cos(0.1), 0, np.sin(0.1)], [0, 1, 0], [-np.sin(0.1), 0, np.cos(0.1)]],
        T=[-100.0, 1.0, 2.0],
        image_size=(800, 600))


@pytest.mark.parametrize("ext", ["yml", "json", "xml"])
def test_calibration_file_round_trip(tmp_path, ext):
    c = _calibration()
    path = str(tmp_path / f"calib.{ext}")
    c.write(path)
    back = handfit.Calibration.read(path)
    for name in ("camera_matrix1", "dist_coeffs1", "camera_matrix2", "dist_coeffs2", "R", "T"):
        np.testing.assert_array_equal(getattr(back, name), getattr(c, name), err_msg=name)
    assert back.image_size == (800, 600) and back.baseline_mm == pytest.approx(np.linalg.norm([-100, 1, 2]))
    text = open(path).read()
    for key in ("cameraMatrix1", "distCoeffs1", "cameraMatrix2", "distCoeffs2", "imageSize"):
        assert key in text  # the file uses cv::stereoCalibrate's names


def test_opencv_dict_round_trip():
    c = _calibration()
    d = c.to_opencv()
    assert set(d) == {"cameraMatrix1", "distCoeffs1", "cameraMatrix2", "distCoeffs2", "R", "T", "imageSize"}
    back = handfit.Calibration.from_opencv(d)
    np.testing.assert_array_equal(back.cam2_from_cam1, c.cam2_from_cam1)
    with pytest.raises(ValueError, match="missing 'T'"):
        handfit.Calibration.from_opencv({k: v for k, v in d.items() if k != "T"})


def test_bad_calibrations_are_refused(tmp_path):
    with pytest.raises(ValueError, match="orthonormal|rotation"):
        handfit.Calibration(R=np.eye(3) * 2)
    with pytest.raises(ValueError, match="zero skew"):
        handfit.Calibration(camera_matrix1=[[600, 1, 320], [0, 600, 240], [0, 0, 1]])
    with pytest.raises(ValueError, match=r"expected \(5,\) or \(4,\)"):
        handfit.Calibration(dist_coeffs1=[0.1, 0.2, 0.3])
    with pytest.raises(RuntimeError, match="nothere.yml"):
        handfit.Calibration.read(str(tmp_path / "nothere.yml"))


def test_detect_on_a_render_equals_the_cli(gl, tmp_path):
    out = tmp_path / "scene"
    run_cli("render", "--out", out)
    run_cli("detect", "--left", out / "left.png", "--right", out / "right.png", "--calib", out / "calib.yml",
            "--out", tmp_path / "markers.json")
    cli = json.loads((tmp_path / "markers.json").read_text())
    # The CLI also records the files the detection came from (for fit --overlay).
    assert cli.pop("images") == {"left": str(out / "left.png"), "right": str(out / "right.png")}
    assert cli.pop("calibration") == str(out / "calib.yml")
    r = handfit.render()
    detection = handfit.detect(r.left.rgb, r.right.rgb, r.calibration)
    assert detection.to_json() == cli
    from_file = handfit.detect(handfit.read_image(str(out / "left.png")), handfit.read_image(str(out / "right.png")),
                               str(out / "calib.yml"))
    assert from_file.to_json() == cli
    visible = [i for i, s in enumerate(detection.status) if s == "ok"]
    assert len(visible) >= 6, detection.status
    np.testing.assert_allclose(detection.markers_mm[visible], r.markers_in_cam1_mm[visible], atol=K_MARKER_TOL_MM)
    assert set(detection.diagnostics) == set(handfit.MARKER_NAMES)

    # ... and the fit of the detected markers equals `handfit fit` on the detect output.
    run_cli("fit", "--hand-scale", "model", "--markers", tmp_path / "markers.json", "--method", "refined", "--out", tmp_path / "fit.json")
    fit = handfit.fit(detection.markers_mm, rays=detection.rays, method="refined")
    assert without_times(fit.to_json()) == without_times(json.loads((tmp_path / "fit.json").read_text()))


def test_detect_refuses_bad_images(gl):
    r = handfit.render()
    with pytest.raises(ValueError, match=r"expected a uint8 image of shape \(H, W, 3\), got dtype float32"):
        handfit.detect(r.left.rgb.astype(np.float32), r.right.rgb, r.calibration)
    with pytest.raises(ValueError, match=r"got shape \(480, 640\)"):
        handfit.detect(r.left.mask, r.right.rgb, r.calibration)
    with pytest.raises(ValueError, match="640x480|320x240"):
        handfit.detect(r.left.rgb[::2, ::2], r.right.rgb[::2, ::2], r.calibration)


def test_image_files(tmp_path):
    rgb = np.zeros((4, 5, 3), dtype=np.uint8)
    rgb[1, 2] = [10, 200, 30]
    path = str(tmp_path / "x.png")
    handfit.write_image(path, rgb)
    np.testing.assert_array_equal(handfit.read_image(path), rgb)
    with pytest.raises(RuntimeError, match="missing.png"):
        handfit.read_image(str(tmp_path / "missing.png"))
