"""Datasets written by ``handfit dataset``, as numpy arrays, ready for a training loop.

    from handfit.dataset import Dataset
    data = Dataset("data/hands")
    sample = data[0]                  # dict of numpy arrays (below)
    loader = torch.utils.data.DataLoader(data, batch_size=8, num_workers=2)   # works as is

``Dataset`` is a map-style dataset (``len``, indexing, iteration) over either layout ``handfit
dataset`` writes: one folder per sample (``--format folders``) or tar files of samples with an
index (``--format webdataset``); an item is the same in both. It is lazy and fork-safe: the
constructor reads only ``manifest.json`` (and the tar files' indexes); each item opens and decodes
its own files (PNG decoding in C++, without the GIL) and keeps nothing open, so worker processes
can share the object. The formats and frames are those of docs/datasets.md; docs/python.md lists
every key.
"""

import json
import math
import os

import numpy as np

from . import _handfit

__all__ = ["Dataset", "IMAGES"]

# The per-view images an item can hold: key suffix -> (file suffix, decoder).
IMAGES = ("rgb", "depth", "mask")
_VIEWS = ("left", "right")
_MANIFEST_FORMAT = "handfit.dataset/1"
_TRUTH_FORMAT = "handfit.dataset-truth/1"
_TAR_INDEX_FORMAT = "handfit.webdataset-index/1"


def _parse_json(text, where):
    """JSON text as the C++ readers take it: ValueError naming `where` for text that is not JSON, and
    for what Python's json module would accept but they refuse (NaN, Infinity, a number beyond a
    double's range such as 1e999, which Python reads as inf)."""

    def number(token):
        value = float(token)
        if not math.isfinite(value):
            shown = f"'{token}'" if len(token) <= 64 else f"'{token[:64]}...' ({len(token)} bytes)"
            raise ValueError(f"{where}: malformed JSON (number overflow parsing {shown})")
        return value

    def integer(token):  # beyond 64 bits a JSON integer is read as a double, as in C++
        return int(token) if len(token) <= 20 and -2**63 <= int(token) < 2**64 else number(token)

    def constant(name):
        raise ValueError(f"{where}: malformed JSON ({name} is not a JSON value)")

    try:
        return json.loads(text, parse_float=number, parse_int=integer, parse_constant=constant)
    except json.JSONDecodeError as e:
        raise ValueError(f"{where}: malformed JSON ({e})") from None


def _read_json(path):
    with open(path, "rb") as f:
        return _parse_json(f.read(), path)


def _points(entries, key, width):
    """(n, width) float64 of entries[i][key], NaN where it is null."""
    out = np.full((len(entries), width), np.nan)
    for i, entry in enumerate(entries):
        value = entry[key]
        if value is not None:
            out[i] = value
    return out


def _calibration_arrays(calibration):
    """A Calibration as a dict of arrays (what DataLoader's default collate stacks)."""
    return {
        "camera_matrix1": calibration.camera_matrix1,
        "dist_coeffs1": calibration.dist_coeffs1,
        "camera_matrix2": calibration.camera_matrix2,
        "dist_coeffs2": calibration.dist_coeffs2,
        "R": calibration.R,
        "T": calibration.T,
        "image_size": np.array(calibration.image_size, dtype=np.int64),
    }


def _transform(rotation_rows, translation_mm):
    out = np.eye(4)
    out[:3, :3] = rotation_rows
    out[:3, 3] = translation_mm
    return out


class _FolderSample:
    """A sample of the folders layout: samples/<key>/<file>."""

    def __init__(self, root, entry):
        self.folder = os.path.join(root, os.path.dirname(entry["files"][0]["path"]))

    def where(self, name):
        return os.path.join(self.folder, name)

    def read(self, name):
        with open(self.where(name), "rb") as f:
            return f.read()


class _TarSample:
    """A sample of the webdataset layout: members <key>.<file> of a tar file, at the offsets its
    index gives (each read opens the tar file, seeks and reads one member)."""

    def __init__(self, root, tar, index, key, members):
        self.tar, self.path, self.index, self.key = tar, os.path.join(root, tar), index, key
        self.members = members  # file name -> (offset, bytes)

    def where(self, name):
        return f"{self.tar}:{self.key}.{name}"

    def read(self, name):
        if name not in self.members:
            raise FileNotFoundError(f"{self.tar}: sample {self.key} has no member {self.key}.{name}")
        offset, size = self.members[name]
        with open(self.path, "rb") as f:
            f.seek(offset)
            data = f.read(size)
        if len(data) != size:
            raise ValueError(f"{self.where(name)}: {len(data)} bytes at offset {offset}, the index says {size}")
        return data


def _tar_samples(root, tar):
    """The samples of one tar file of the manifest, from its index (handfit.webdataset-index/1)."""
    index = _read_json(os.path.join(root, tar["index"]["path"]))
    if index.get("format") != _TAR_INDEX_FORMAT:
        raise ValueError(f"{tar['index']['path']}: format {index.get('format')!r}, expected {_TAR_INDEX_FORMAT!r}")
    samples = []
    for sample in index["samples"]:
        prefix = sample["key"] + "."
        members = {m["name"][len(prefix):]: (m["offset"], m["bytes"]) for m in sample["members"]}
        samples.append(_TarSample(root, index["tar"], sample["index"], sample["key"], members))
    return samples


class Dataset:
    """A ``handfit dataset`` folder as a sequence of samples (dicts of numpy arrays).

    images: which per-view images to decode, a subset of IMAGES (fewer is faster).
    views: ``("left", "right")`` or one of them.
    """

    def __init__(self, path, images=IMAGES, views=_VIEWS):
        self.root = os.fspath(path)
        unknown = set(images) - set(IMAGES)
        if unknown:
            raise ValueError(f"images: unknown {sorted(unknown)}; choose from {list(IMAGES)}")
        unknown = set(views) - set(_VIEWS)
        if unknown:
            raise ValueError(f"views: unknown {sorted(unknown)}; choose from {list(_VIEWS)}")
        self.images = tuple(images)
        self.views = tuple(views)
        manifest_path = os.path.join(self.root, "manifest.json")
        if not os.path.isfile(manifest_path):
            hint = ""
            if os.path.isdir(os.path.join(self.root, "shards")):
                hint = " (a sharded run: join the shards with `handfit dataset merge` first)"
            raise FileNotFoundError(f"{self.root}: no manifest.json, not a handfit dataset{hint}")
        manifest = _read_json(manifest_path)
        if manifest.get("format") != _MANIFEST_FORMAT:
            raise ValueError(f"{manifest_path}: format {manifest.get('format')!r}, expected {_MANIFEST_FORMAT!r}")
        self.name = manifest.get("name", "")
        self.seed = manifest["seed"]
        self.config = manifest["config"]
        layout = manifest.get("layout", "folders")
        if layout == "folders":
            self._samples = [_FolderSample(self.root, s) for s in manifest["samples"]]
        elif layout == "webdataset":
            self._samples = [sample for tar in manifest["tars"] for sample in _tar_samples(self.root, tar)]
        else:
            raise ValueError(f"{manifest_path}: layout {layout!r}, expected 'folders' or 'webdataset'")
        self.layout = layout
        if layout == "webdataset" and [s.index for s in self._samples] != list(range(len(self._samples))):
            raise ValueError(f"{manifest_path}: the tar files' indexes do not list samples 0..{manifest['count'] - 1} in order")
        if len(self._samples) != manifest["count"]:
            raise ValueError(f"{manifest_path}: lists {len(self._samples)} samples, count says {manifest['count']}")

    def __len__(self):
        return len(self._samples)

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def sample_dir(self, index):
        """The folder of sample `index` (folders layout), under the dataset path as it was given."""
        sample = self._samples[self._checked(index)]
        if not isinstance(sample, _FolderSample):
            raise ValueError(f"sample {index} is in a tar file ({sample.tar}), not a folder")
        return sample.folder

    def read_file(self, index, name):
        """The bytes of one file of sample `index` ("left.png", "truth.json", ...), in either layout."""
        return self._samples[self._checked(index)].read(name)

    def truth(self, index):
        """The sample's truth.json as a dict (every field, including the record of its draws)."""
        truth = _parse_json(self.read_file(index, "truth.json"), f"sample {index} truth.json")
        if truth.get("format") != _TRUTH_FORMAT:
            raise ValueError(f"sample {index}: truth.json format {truth.get('format')!r}, expected {_TRUTH_FORMAT!r}")
        return truth

    def coco(self, view):
        """annotations/<view>.json, the COCO keypoint annotations of one view ("left" or "right")."""
        if view not in _VIEWS:
            raise ValueError(f"view: {view!r}, expected one of {list(_VIEWS)}")
        return _read_json(os.path.join(self.root, "annotations", view + ".json"))

    def __getitem__(self, index):
        index = self._checked(index)
        sample = self._samples[index]
        truth = self.truth(index)
        item = {
            "index": index,
            "pose": np.array(truth["pose"]["q_mm_rad"], dtype=np.float64),
            "hand_scale": np.array([truth["hand_scale"]["uniform"], *truth["hand_scale"]["finger"]]),
            "hand": truth.get("hand", "right"),
            "hand_shape": (_handfit.HandShape.parse(json.dumps(truth["hand_shape"]), f"sample {index} hand_shape")
                           if "hand_shape" in truth else _handfit.HandShape()).vector,
            "cam1_from_world": _transform(truth["cam1_from_world"]["rotation"],
                                          truth["cam1_from_world"]["translation_mm"]),
            "markers_in_cam1_mm": np.array([m["in_cam1_mm"] for m in truth["markers"]]),
            "markers_in_world_mm": np.array([m["in_world_mm"] for m in truth["markers"]]),
            "markers_removed": np.array([m["removed"] for m in truth["markers"]], dtype=bool),
            "keypoints_in_cam1_mm": np.array([k["in_cam1_mm"] for k in truth["keypoints"]]),
            "keypoints_in_world_mm": np.array([k["in_world_mm"] for k in truth["keypoints"]]),
            "calibration": _calibration_arrays(
                _handfit.Calibration.parse(sample.read("calib.yml").decode("utf-8"), sample.where("calib.yml"))),
        }
        units = truth["depth_units_per_mm"]
        for view in truth["views"]:
            name = view["name"]
            if name not in self.views:
                continue
            item[name + "_keypoints_px"] = _points(view["keypoints"], "px", 2)
            item[name + "_keypoints_visibility"] = np.array([k["v"] for k in view["keypoints"]], dtype=np.int8)
            item[name + "_markers_px"] = _points(view["markers"], "px", 2)
            item[name + "_markers_visibility"] = np.array([m["v"] for m in view["markers"]], dtype=np.int8)
            item[name + "_bbox_px"] = np.array(view["bbox_px"], dtype=np.float64)
            self._load_images(item, sample, view, units)
        return item

    def _load_images(self, item, sample, view, units_per_mm):
        name = view["name"]
        for kind in self.images:
            file = view[{"rgb": "image", "depth": "depth", "mask": "mask"}[kind]]
            data, what = sample.read(file), sample.where(file)
            if kind == "rgb":
                item[name + "_rgb"] = _handfit._decode_png_rgb(data, what)
            elif kind == "depth":
                item[name + "_depth_mm"] = _handfit._decode_png_depth16(data, units_per_mm, what)
            else:
                item[name + "_mask"] = _handfit._decode_png_gray8(data, what)

    def _checked(self, index):
        n = len(self)
        if not isinstance(index, (int, np.integer)):
            raise TypeError(f"dataset index must be an integer, got {type(index).__name__}")
        i = int(index) + n if index < 0 else int(index)
        if not 0 <= i < n:
            raise IndexError(f"sample {index} out of range for a dataset of {n} samples")
        return i

    def __repr__(self):
        return f"Dataset({self.root!r}: {len(self)} samples, {self.layout}, seed {self.seed})"
