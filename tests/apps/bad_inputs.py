#!/usr/bin/env python3
"""Replays the bad-input catalogue of docs/bad-inputs.md through the handfit CLI.

Every row of the catalogue's table is one command, run in a scratch folder that holds the
fixtures made below; the row says the exit code and a part of the message the command must give.
Each run must also end by itself (a time limit), never by a signal, never with a sanitizer
report, and leave no temporary file behind. The same script runs the sanitizer build's CLI in CI,
with --fixture-cli naming the normal build's CLI: the fixtures' renders (a two-sample dataset)
take minutes under ASan at -O0, and only the commands of the rows are under test.

  bad_inputs.py --cli build/bin/handfit --doc docs/bad-inputs.md [--fixture-cli CLI] [--only SUBSTRING]
                [--skip-gl]
"""

import argparse
import json
import os
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

BEGIN = "<!-- catalogue:begin -->"
END = "<!-- catalogue:end -->"
TIMEOUT_S = 180
# A refusal is one line: longer stderr means a message echoes a whole value (or a library chatters).
MAX_STDERR_BYTES = 2000
# What a crash or a sanitizer prints; none of it may appear in any run.
FORBIDDEN = ["AddressSanitizer", "LeakSanitizer", "runtime error:", "terminate called", "Segmentation fault",
             "std::bad_alloc", "Assertion", "json.exception",
             # the libraries' own chatter around the command's message
             "libpng error", "libpng warning", "[ WARN:", "[ERROR:", "Logging before InitGoogleLogging"]


def catalogue_rows(doc_path):
    """(command, exit code, message part) per table row between the catalogue markers."""
    text = open(doc_path, encoding="utf-8").read()
    if BEGIN not in text or END not in text:
        sys.exit(f"{doc_path}: no catalogue markers {BEGIN} ... {END}")
    rows = []
    for line in text.split(BEGIN, 1)[1].split(END, 1)[0].splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[0].startswith("`handfit"):
            continue
        command = cells[0].strip("`")
        message = cells[3].strip("`").replace("\\|", "|")
        rows.append((command, int(cells[2]), message))
    if not rows:
        sys.exit(f"{doc_path}: the catalogue has no rows")
    return rows


def write_json(path, value):
    with open(path, "w", encoding="utf-8") as f:
        json.dump(value, f)


def small_png(width, height):
    """A valid 8-bit RGB PNG of a gradient."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    raw = b"".join(b"\0" + bytes((x + y) % 256 for x in range(3 * width)) for y in range(height))
    chunk = lambda kind, data: (struct.pack(">I", len(data)) + kind + data +
                                struct.pack(">I", zlib.crc32(kind + data)))
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


def png_header(width, height):
    """A PNG signature and IHDR chunk claiming width x height RGB: what a decompression bomb shows first."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    chunk = struct.pack(">I", len(ihdr)) + b"IHDR" + ihdr
    return b"\x89PNG\r\n\x1a\n" + chunk + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr)) + b"\0" * 64


CALIB_YAML = """%YAML:1.0
---
imageSize: [ 640, 480 ]
cameraMatrix1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 800., 0., 319.5, 0., 800., 239.5, 0., 0., 1. ]
distCoeffs1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
cameraMatrix2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 800., 0., 319.5, 0., 800., 239.5, 0., 0., 1. ]
distCoeffs2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ TX, 0., 0. ]
"""


def run_cli(cli, args, cwd):
    return subprocess.run([cli] + args, cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT_S)


def make_marker_fixtures(cli, d):
    r = run_cli(cli, ["pose", "--gesture", "open", "--markers-out", "open.json"], d)
    if r.returncode != 0:
        sys.exit("fixture: handfit pose failed:\n" + r.stdout + r.stderr)
    good = json.load(open(os.path.join(d, "open.json")))
    markers = {"units": "mm", "markers": good["markers"]}
    write_json(os.path.join(d, "markers.json"), markers)
    huge = json.loads(json.dumps(markers))
    huge["markers"]["wrist"] = [1e300, 0.0, 0.0]
    write_json(os.path.join(d, "huge.json"), huge)
    metres = {"units": "mm", "markers": {k: [c / 1000 for c in v] for k, v in markers["markers"].items()}}
    write_json(os.path.join(d, "metres_as_mm.json"), metres)
    write_json(os.path.join(d, "mm_labelled_m.json"), {"units": "m", "markers": markers["markers"]})
    with open(os.path.join(d, "huge.jsonl"), "w", encoding="utf-8") as f:
        f.write(json.dumps(huge) + "\n")
    # A number beyond double's range: the JSON library calls it out_of_range, not a parse error.
    overflow = '{"units": "mm", "markers": {"wrist": [1e999, 0, 0]}}\n'
    with open(os.path.join(d, "overflow.json"), "w", encoding="utf-8") as f:
        f.write(overflow)
    with open(os.path.join(d, "overflow.jsonl"), "w", encoding="utf-8") as f:
        f.write(json.dumps(markers) + "\n" + overflow)
    # A 40 MiB string: as a value the message quotes its start and length, and without its
    # closing quote the JSON library's reason (which quotes the rest of the file) is cut the same way.
    long_text = "x" * (40 << 20)
    with open(os.path.join(d, "long_units.json"), "w", encoding="utf-8") as f:
        f.write('{"units": "' + long_text + '", "markers": {}}')
    with open(os.path.join(d, "unterminated.json"), "w", encoding="utf-8") as f:
        f.write('{"units": "' + long_text)
    os.mkdir(os.path.join(d, "folder"))
    with open(os.path.join(d, "bad_constrained.json"), "w", encoding="utf-8") as f:
        json.dump({"format": "handfit.pose/1", "constrained": "yes", "angles_deg": {}}, f)


def make_scene_fixtures(d):
    rig = json.load(open(os.path.join(SOURCE_DIR, "scenes", "rigs", "default.json")))
    scene = json.load(open(os.path.join(SOURCE_DIR, "scenes", "default.json")))
    for name, change in [("wide_image", lambda r: r.update(image_size=[4294967936, 480])),
                         ("huge_render", lambda r: r.update(image_size=[16384, 16384])),
                         ("distortion", lambda r: r.update(distortion=[1e308, 0, 0, 0, 0])),
                         ("camera_inside", lambda r: r.update(vergence_deg="converge",
                                                              placement=dict(r["placement"], distance_mm=1.0)))]:
        r = json.loads(json.dumps(rig))
        change(r)
        s = dict(scene, rig=r)
        write_json(os.path.join(d, name + ".json"), s)


def make_config_fixtures(d):
    config = json.load(open(os.path.join(SOURCE_DIR, "tests", "dataset", "data", "small.json")))
    config["output"] = {"depth_units_per_mm": 1000}
    write_json(os.path.join(d, "deep_depth.json"), config)


def make_image_fixtures(d):
    with open(os.path.join(d, "calib.yml"), "w", encoding="utf-8") as f:
        f.write(CALIB_YAML.replace("TX", "-120."))
    with open(os.path.join(d, "calib_metres.yml"), "w", encoding="utf-8") as f:
        f.write(CALIB_YAML.replace("TX", "-0.12"))
    # Malformed YAML on which OpenCV's reader never returns (a fuzzer's finding), and nesting deep
    # enough to overflow the stack of OpenCV's recursive reader.
    with open(os.path.join(d, "calib_hang.yml"), "w", encoding="utf-8") as f:
        f.write("%YAML:1.0\n---imageSize: [ 6400 ]\ncam-3\n   dt:   rows: 3\n")
    with open(os.path.join(d, "calib_deep.yml"), "w", encoding="utf-8") as f:
        f.write("%YAML:1.0\n---\nimageSize: " + "[" * 60000 + "]" * 60000 + "\n")
    with open(os.path.join(d, "bomb.png"), "wb") as f:
        f.write(png_header(10000, 10000))
    corrupt = bytearray(small_png(64, 48))
    corrupt[60] ^= 0xFF  # inside the IDAT data
    with open(os.path.join(d, "corrupt.png"), "wb") as f:
        f.write(bytes(corrupt))


def make_dataset_fixtures(cli, d):
    """A two-sample dataset and broken copies of it (needs OSMesa)."""
    config = os.path.join(SOURCE_DIR, "tests", "dataset", "data", "small.json")
    for shard in ("0/2", "1/2"):
        r = run_cli(cli, ["dataset", "--config", config, "--count", "2", "--shard", shard, "--out", "shards"], d)
        if r.returncode != 0:
            sys.exit("fixture: handfit dataset failed:\n" + r.stdout + r.stderr)
    # A shard whose PNG is corrupt after it was written: merge must not call the result a dataset.
    shutil.copytree(os.path.join(d, "shards"), os.path.join(d, "corrupt_shards"))
    png = os.path.join(d, "corrupt_shards", "samples", "000001", "left.png")
    with open(png, "r+b") as f:
        f.seek(100)
        f.write(b"\xff\xff\xff\xff")
    # Shard indexes whose entries have the wrong types: named by file and key, not by the JSON library.
    for name, change in [("shard_records_text", lambda s: s.update(records="x")),
                         ("shard_index_text", lambda s: s["shard"].update(index="a"))]:
        shutil.copytree(os.path.join(d, "shards"), os.path.join(d, name))
        index_path = os.path.join(d, name, "shards", "shard-00000-of-00002.json")
        index = json.load(open(index_path))
        change(index)
        write_json(index_path, index)
    shutil.copytree(os.path.join(d, "shards"), os.path.join(d, "dataset"))
    r = run_cli(cli, ["dataset", "merge", "--out", "dataset"], d)
    if r.returncode != 0:
        sys.exit("fixture: handfit dataset merge failed:\n" + r.stdout + r.stderr)
    # A manifest entry that points outside the dataset.
    shutil.copytree(os.path.join(d, "dataset"), os.path.join(d, "escaping"))
    manifest_path = os.path.join(d, "escaping", "manifest.json")
    manifest = json.load(open(manifest_path))
    manifest["samples"][0]["files"][0]["path"] = "../../../../../../etc/passwd"
    write_json(manifest_path, manifest)
    # An extra file in a sample folder.
    shutil.copytree(os.path.join(d, "dataset"), os.path.join(d, "extra"))
    with open(os.path.join(d, "extra", "samples", "000000", "notes.txt"), "w", encoding="utf-8") as f:
        f.write("not part of a sample\n")
    # A deleted file: reported once.
    shutil.copytree(os.path.join(d, "dataset"), os.path.join(d, "deleted"))
    os.remove(os.path.join(d, "deleted", "samples", "000000", "right_mask.png"))
    # A manifest whose count is not a number.
    shutil.copytree(os.path.join(d, "dataset"), os.path.join(d, "bad_count"))
    manifest_path = os.path.join(d, "bad_count", "manifest.json")
    manifest = json.load(open(manifest_path))
    manifest["count"] = "two"
    write_json(manifest_path, manifest)
    # Manifests whose entries have the wrong types: each is named by its key (two crashed verify).
    for name, change in [("samples_text", lambda m: m.update(samples="x")),
                         ("index_text", lambda m: m["samples"][0].update(index="a")),
                         ("sha_number", lambda m: m["samples"][0]["files"][0].update(sha256=5))]:
        shutil.copytree(os.path.join(d, "dataset"), os.path.join(d, name))
        manifest_path = os.path.join(d, name, "manifest.json")
        manifest = json.load(open(manifest_path))
        change(manifest)
        write_json(manifest_path, manifest)


def temporaries(d):
    found = []
    for root, _, files in os.walk(d):
        found += [os.path.join(root, f) for f in files if f.endswith(".tmp")]
    return sorted(found)


def main():
    global SOURCE_DIR
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cli", required=True)
    parser.add_argument("--doc", required=True)
    parser.add_argument("--only", default="", help="run only the rows whose command contains this")
    parser.add_argument("--skip-gl", action="store_true", help="leave out the rows that need a rendered dataset")
    parser.add_argument("--fixture-cli", default="", help="the CLI that makes the fixtures (default: --cli)")
    args = parser.parse_args()
    SOURCE_DIR = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    cli = os.path.abspath(args.cli)
    fixture_cli = os.path.abspath(args.fixture_cli) if args.fixture_cli else cli
    rows = [r for r in catalogue_rows(args.doc) if args.only in r[0]]
    needs_dataset = lambda command: "dataset verify" in command or "dataset merge" in command
    if args.skip_gl:
        rows = [r for r in rows if not needs_dataset(r[0])]
    scratch = tempfile.mkdtemp(prefix="handfit_bad_inputs_")
    failures = []
    try:
        make_marker_fixtures(fixture_cli, scratch)
        make_scene_fixtures(scratch)
        make_image_fixtures(scratch)
        make_config_fixtures(scratch)
        if any(needs_dataset(r[0]) for r in rows):
            make_dataset_fixtures(fixture_cli, scratch)
        before = temporaries(scratch)
        for command, exit_code, message in rows:
            words = shlex.split(command)[1:]
            try:
                r = run_cli(cli, words, scratch)
            except subprocess.TimeoutExpired:
                failures.append(f"{command}: still running after {TIMEOUT_S} s")
                continue
            output = r.stdout + r.stderr
            problems = []
            if r.returncode != exit_code:
                problems.append(f"exit {r.returncode}, expected {exit_code}")
            if message not in output:
                problems.append(f"no '{message}' in the output")
            problems += [f"the output has '{f}'" for f in FORBIDDEN if f in output]
            if len(r.stderr) > MAX_STDERR_BYTES:
                problems.append(f"{len(r.stderr)} bytes on stderr, over {MAX_STDERR_BYTES}")
            left = [t for t in temporaries(scratch) if t not in before]
            if left:
                problems.append(f"left temporaries {left}")
            if problems:
                failures.append(f"{command}: " + "; ".join(problems) + "\n    output: " + output.strip()[-600:])
            else:
                print(f"ok: {command}")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    for f in failures:
        print("FAILED: " + f)
    print(f"{len(rows) - len(failures)} passed, {len(failures)} failed")
    return 1 if failures else 0


SOURCE_DIR = ""

if __name__ == "__main__":
    sys.exit(main())
