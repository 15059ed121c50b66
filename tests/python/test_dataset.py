"""handfit.dataset.Dataset on a small dataset written by `handfit dataset`: every field against
the files and the geometry, and a DataLoader-style loop in worker processes."""

import json
import multiprocessing
import os
import pickle

import numpy as np
import pytest

import handfit
from handfit.dataset import Dataset
from conftest import run_cli

K_COUNT = 6
K_PROJECTION_TOL_PX = 1e-6  # our numpy projection vs the stored px (verify allows 0.01 px; measured ~1e-13)


@pytest.fixture(scope="module")
def root(tmp_path_factory, gl):
    out = tmp_path_factory.mktemp("data") / "hands"
    run_cli("dataset", "--count", K_COUNT, "--out", out, "--jobs", 2, "--seed", 17)
    return str(out)


def _project(points_mm, k, dist):
    """OpenCV's pinhole with (k1, k2, p1, p2, k3), written out in numpy: an independent check."""
    x, y = points_mm[:, 0] / points_mm[:, 2], points_mm[:, 1] / points_mm[:, 2]
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([k[0, 0] * xd + k[0, 2], k[1, 1] * yd + k[1, 2]], axis=1)


def test_items_hold_every_field(root):
    data = Dataset(root)
    assert len(data) == K_COUNT and data.seed == 17
    item = data[0]
    h, w = item["left_rgb"].shape[:2]
    expected = {
        "left_rgb": ((h, w, 3), np.uint8), "right_rgb": ((h, w, 3), np.uint8),
        "left_depth_mm": ((h, w), np.float32), "left_mask": ((h, w), np.uint8),
        "left_keypoints_px": ((21, 2), np.float64), "left_keypoints_visibility": ((21,), np.int8),
        "right_markers_px": ((7, 2), np.float64), "right_markers_visibility": ((7,), np.int8),
        "keypoints_in_cam1_mm": ((21, 3), np.float64), "markers_in_cam1_mm": ((7, 3), np.float64),
        "pose": ((27,), np.float64), "hand_scale": ((6,), np.float64), "cam1_from_world": ((4, 4), np.float64),
        "markers_removed": ((7,), np.bool_),
    }
    for key, (shape, dtype) in expected.items():
        assert item[key].shape == shape and item[key].dtype == dtype, key
    assert item["calibration"]["camera_matrix1"].shape == (3, 3)
    assert item["index"] == 0


def test_images_equal_the_files(root):
    data = Dataset(root)
    item = data[2]
    folder = data.sample_dir(2)
    np.testing.assert_array_equal(item["left_rgb"], handfit.read_image(os.path.join(folder, "left.png")))
    truth = data.truth(2)
    units = truth["depth_units_per_mm"]
    mask, depth = item["right_mask"], item["right_depth_mm"]
    assert (depth[mask > 0] > 0).all()  # every labelled pixel has a depth (occluders: depth, label 0)
    # depth comes from 16-bit values in units of 1/units mm
    values = item["left_depth_mm"] * units
    assert np.abs(values - np.rint(values)).max() < 1e-3


def test_geometry_agrees_with_the_calibration(root, model):
    data = Dataset(root)
    for i in range(len(data)):
        item = data[i]
        cal = item["calibration"]
        px = _project(item["keypoints_in_cam1_mm"], cal["camera_matrix1"], cal["dist_coeffs1"])
        np.testing.assert_allclose(px, item["left_keypoints_px"], atol=K_PROJECTION_TOL_PX)
        in_cam2 = item["markers_in_cam1_mm"] @ cal["R"].T + cal["T"]
        px2 = _project(in_cam2, cal["camera_matrix2"], cal["dist_coeffs2"])
        np.testing.assert_allclose(px2, item["right_markers_px"], atol=K_PROJECTION_TOL_PX)
        # visible markers sit on their own label in the mask (2 + marker id)
        for m in np.flatnonzero(item["left_markers_visibility"] == 2):
            u, v = np.rint(item["left_markers_px"][m]).astype(int)
            assert item["left_mask"][v, u] == 2 + m
        # the pose's keypoints (hand scale applied) moved into camera 1 are the stored ones
        scaled = handfit.HandModel(hand_scale=item["hand_scale"][0], finger_scale=item["hand_scale"][1:])
        world = scaled.keypoints(item["pose"])
        cam = item["cam1_from_world"]
        np.testing.assert_allclose(world @ cam[:3, :3].T + cam[:3, 3], item["keypoints_in_cam1_mm"], atol=1e-6)


def test_indexing_iteration_and_refusals(root, tmp_path):
    data = Dataset(root, images=("mask",), views=("left",))
    assert [item["index"] for item in data] == list(range(K_COUNT))
    assert data[-1]["index"] == K_COUNT - 1
    assert "left_rgb" not in data[0] and "right_mask" not in data[0] and "left_mask" in data[0]
    with pytest.raises(IndexError, match=f"sample {K_COUNT} out of range"):
        data[K_COUNT]
    with pytest.raises(TypeError):
        data["0"]
    with pytest.raises(ValueError, match="unknown"):
        Dataset(root, images=("normals",))
    with pytest.raises(FileNotFoundError, match="no manifest.json"):
        Dataset(str(tmp_path))


def test_coco(root):
    data = Dataset(root)
    coco = data.coco("left")
    assert len(coco["images"]) == K_COUNT and len(coco["annotations"]) == K_COUNT
    assert len(coco["categories"][0]["keypoints"]) == 28
    ann = coco["annotations"][1]
    item = data[1]
    kp = np.array(ann["keypoints"], dtype=float).reshape(28, 3)
    v = kp[:21, 2].astype(int)
    np.testing.assert_array_equal(v, item["left_keypoints_visibility"])
    np.testing.assert_allclose(kp[:21][v > 0, :2], item["left_keypoints_px"][v > 0])
    with pytest.raises(ValueError, match="view"):
        data.coco("centre")


def _collate(items):
    """What a DataLoader's default collate does with our items: stack each key."""
    out = {}
    for key in items[0]:
        if isinstance(items[0][key], dict):
            out[key] = _collate([it[key] for it in items])
        else:
            out[key] = np.stack([np.asarray(it[key]) for it in items])
    return out


def _load(args):
    data, indices = args
    return _collate([data[i] for i in indices])


@pytest.mark.parametrize("start_method", ["fork", "spawn"])
def test_worker_processes_read_what_the_main_process_reads(root, start_method):
    """A DataLoader-style loop: batches built in worker processes (the dataset pickled to them, or
    inherited through fork) equal the batches built here, byte for byte."""
    data = Dataset(root)
    pickle.loads(pickle.dumps(data))  # what spawn-started workers receive
    batches = [(data, [0, 1, 2]), (data, [3, 4, 5])]
    ctx = multiprocessing.get_context(start_method)
    with ctx.Pool(2) as pool:
        from_workers = pool.map(_load, batches)
    for (_, indices), batch in zip(batches, from_workers):
        here = _load((data, indices))
        assert batch.keys() == here.keys()
        for key in ("left_rgb", "right_depth_mm", "left_mask", "pose", "left_keypoints_px"):
            assert batch[key].tobytes() == here[key].tobytes(), key
        assert batch["left_rgb"].shape[0] == 3


def test_torch_dataloader_if_installed(root):
    torch = pytest.importorskip("torch")
    loader = torch.utils.data.DataLoader(Dataset(root), batch_size=3, num_workers=2)
    batches = list(loader)
    assert len(batches) == 2 and batches[0]["left_rgb"].shape[0] == 3


@pytest.mark.parametrize("text, reason", [
    ('{"format": "handfit.dataset/1", "seed": 1e999}', r"number overflow parsing '1e999'"),
    ('{"format": "handfit.dataset/1", "seed": NaN}', r"NaN is not a JSON value"),
    ('{"format": "handfit.dataset/1", "seed": -Infinity}', r"-Infinity is not a JSON value"),
    ('{"format": "handfit.dataset/1", "seed": 1' + "0" * 400 + "}",
     r"number overflow parsing '1000000000000000000000000000000000000000000000000000000000000000\.\.\.' \(401 bytes\)"),
    ('{"format": "handfit.dataset/1", "seed": ', r"Expecting value"),
])
def test_manifest_json_is_read_as_the_cli_reads_it(tmp_path, text, reason):
    """Python's json module reads 1e999 as inf and takes NaN: the C++ readers refuse both, so does Dataset."""
    (tmp_path / "manifest.json").write_text(text)
    with pytest.raises(ValueError, match=rf"manifest\.json: malformed JSON \({reason}"):
        Dataset(str(tmp_path))
