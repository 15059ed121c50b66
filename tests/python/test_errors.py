"""Refusals: a C++ error reaches Python as ValueError / RuntimeError with the CLI's message; wrong
shapes and dtypes name the expected shape; nothing crashes the interpreter."""

import os
import subprocess
import sys

import numpy as np
import pytest

import handfit
from conftest import cli_error, markers_json, write_json


def test_cpp_messages_are_the_clis(model, tmp_path):
    path = write_json(tmp_path / "m.json", markers_json(model.marker_sites(model.gesture("open"))))
    for cli_args, py_kwargs in [
        (["--method", "magic"], {"method": "magic"}),
        (["--hand-scale", "5"], {"hand_scale": 5.0}),
        (["--method", "exact", "--finger-prior", "gestures", "--marker-noise-mm", "1"],
         {"method": "exact", "finger_prior": "gestures", "marker_noise_mm": 1.0}),
    ]:
        expected = cli_error("fit", "--markers", path, "--out", tmp_path / "o.json", *cli_args)
        with pytest.raises(ValueError) as err:
            handfit.fit(model.marker_sites(model.gesture("open")), **py_kwargs)
        assert str(err.value) == expected


@pytest.mark.parametrize("markers, message", [
    (np.zeros((6, 3)), r"markers: expected a float array of shape \(7, 3\) .*got shape \(6, 3\)"),
    (np.zeros((7, 3, 1)), r"got shape \(7, 3, 1\)"),
    (np.zeros(21), r"got shape \(21,\)"),
    (np.array([["a"] * 3] * 7), r"got dtype <U1"),
    (np.zeros((7, 3), dtype=complex), r"got dtype complex128"),
    (np.zeros((7, 3), dtype=bool), r"got dtype bool"),
    ("wrist", r"got dtype <U5"),
    (None, r"got dtype object"),
    (object(), r"got dtype object"),
])
def test_wrong_marker_arrays(markers, message):
    with pytest.raises(ValueError, match=message):
        handfit.fit(markers)


def test_partly_missing_or_infinite_markers(model):
    markers = model.marker_sites(model.gesture("open"))
    markers[4, 1] = np.nan
    with pytest.raises(ValueError, match=r"marker 4 \(middle\) is \[.*nan.*\]: give three finite numbers"):
        handfit.fit(markers)
    markers[4] = [np.inf, 0, 0]
    with pytest.raises(ValueError, match=r"marker 4 \(middle\)"):
        handfit.fit(markers)
    with pytest.raises(ValueError, match=r"markers\[1\]: marker 4"):
        handfit.fit_batch(np.stack([model.marker_sites(model.gesture("open")), markers]))


def test_integer_and_float32_arrays_are_accepted(model):
    markers = model.marker_sites(model.gesture("open"))
    a = handfit.fit(markers.astype(np.float32))
    assert a.status == "ok"
    b = handfit.fit(np.rint(markers).astype(np.int64))
    assert b.status in ("ok", "clamped")
    c = handfit.fit(markers.tolist())
    np.testing.assert_array_equal(c.pose, handfit.fit(markers).pose)
    strided = np.zeros((7, 6))
    strided[:, ::2] = markers
    np.testing.assert_array_equal(handfit.fit(strided[:, ::2]).pose, handfit.fit(markers).pose)


def test_wrong_rays(model):
    markers = model.marker_sites(model.gesture("open"))
    with pytest.raises(ValueError, match=r"rays: expected a float array of shape \(7, 2, 3\)"):
        handfit.fit(markers, rays=np.zeros((7, 6)), method="refined")
    rays = np.full((7, 2, 3), np.nan)
    rays[2] = [[0, 0, 0], [0, 0, 1]]
    with pytest.raises(ValueError, match=r"ray of marker 2 \(thumb\): the marker has a point too"):
        handfit.fit(markers, rays=rays, method="refined")
    markers[2] = np.nan
    rays[2] = [[0, 0, 0], [0, 0, 0]]
    with pytest.raises(ValueError, match="non-zero direction"):
        handfit.fit(markers, rays=rays, method="refined")


def test_other_refusals(model, fitter):
    with pytest.raises(ValueError, match=r"hand_scale: 'big' is neither"):
        handfit.fit(np.zeros((7, 3)), hand_scale="big")
    with pytest.raises(ValueError, match="finger_prior needs marker_noise_mm"):
        handfit.fit(np.zeros((7, 3)), method="refined", finger_prior="gestures")
    with pytest.raises(ValueError, match="marker_noise_mm is only used with finger_prior"):
        handfit.fit(np.zeros((7, 3)), marker_noise_mm=1.0)
    with pytest.raises(ValueError, match=r"threads: -1 must be >= 0"):
        fitter.fit_batch(np.zeros((1, 7, 3)), threads=-1)
    with pytest.raises(ValueError, match=r"expected a float array of shape \(N, 7, 3\)"):
        fitter.fit_batch(np.zeros((7, 3)))
    with pytest.raises(TypeError):
        handfit.fit(np.zeros((7, 3)), methd="exact")  # a misspelt keyword is not silently ignored


def test_degenerate_markers_are_a_failed_status_not_an_exception():
    result = handfit.fit(np.zeros((7, 3)))
    assert result.status == "failed" and result.message
    assert np.isfinite(result.pose).all()
    all_missing = handfit.fit(np.full((7, 3), np.nan))
    assert all_missing.status == "failed"


def test_no_gl_is_a_runtime_error(tmp_path):
    """Where OSMesa offers no OpenGL 3.3, Renderer() raises RuntimeError with the CLI's message. The
    child process's Mesa is told to offer GL 3.0 (MESA_GL_VERSION_OVERRIDE)."""
    code = ("import handfit\n"
            "print(handfit.gl_available())\n"
            "try:\n    handfit.render()\nexcept RuntimeError as e:\n    print('RuntimeError:', e)\n")
    env = dict(os.environ, MESA_GL_VERSION_OVERRIDE="3.0")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr  # never a crash
    available, error = proc.stdout.splitlines()
    assert available == "False"
    cli = subprocess.run([os.environ["HANDFIT_CLI"], "render", "--out", str(tmp_path / "x")], capture_output=True,
                         text=True, env=env, timeout=120)
    assert cli.returncode != 0
    assert error == "RuntimeError: " + cli.stderr.strip().removeprefix("handfit: error: ")
    assert "OpenGL 3.3 needed" in error


def test_values_no_json_text_holds_are_refused_by_name(model):
    """A dict given where a JSON document is read (a pose, a scene) may hold what no JSON text can:
    inf, nan, an integer beyond 64 bits. Each is a ValueError naming its key, not a cast error."""
    pose = model.pose_to_json(model.gesture("open"))
    name = next(iter(pose["angles_deg"]))
    for value, message in [(float("inf"), r"inf is not a finite number"),
                           (float("nan"), r"nan is not a finite number"),
                           (2**70, r"an integer of 71 bits, outside the 64-bit range"),
                           (-2**64, r"an integer of 65 bits, outside the 64-bit range"),
                           (10**5000, r"an integer of 16610 bits, outside the 64-bit range")]:
        bad = dict(pose, angles_deg=dict(pose["angles_deg"], **{name: value}))
        with pytest.raises(ValueError, match=rf"^pose\.angles_deg\.{name}: {message}$"):
            model.pose_from_json(bad)
    # The 64-bit integers themselves are JSON numbers (a finger angle of 0 given as an int).
    exact = dict(pose, angles_deg=dict(pose["angles_deg"], **{name: 0}))
    assert np.isfinite(model.pose_from_json(exact)).all()
