#!/usr/bin/env python3
"""Compares two report metrics.json files (handfit.report_metrics/1), timings aside.

    scripts/diff-metrics.py BEFORE/metrics.json AFTER/metrics.json [--rel-tol R] [--ignore REGEX]...

Exit 0 when every number, string and list is equal (within --rel-tol, default 0: bit-equal as
written), 1 with one line per difference otherwise, 2 on bad input. Left out of the comparison:
the run's provenance (version, date, machine, command line, run time) and every timing, i.e. a
key (the last component of its JSON pointer) that ends in _us, _ms, _s or per_s, starts with
speedup or ms_per (us_per, s_per) or holds time_ratio (a ratio of two times, e.g.
fit_time_ratio_calibrated_to_default), a target_met beside such a key, and a target row whose
unit is a time or a rate (frames/s). Keys present on one side
only are differences.
Used to show that a change which should not alter results (a refactoring) does not:

    build/bin/handfit report --quick --out /tmp/before   # on the old commit
    build/bin/handfit report --quick --out /tmp/after    # on the new one
    scripts/diff-metrics.py /tmp/before/metrics.json /tmp/after/metrics.json
"""
import argparse
import json
import math
import re
import sys

PROVENANCE = {"/version", "/date_utc", "/machine", "/run_time_s", "/command"}
TIMING_KEY = re.compile(r"(_us|_ms|_s|per_s)$|^(speedup|us_per|ms_per|s_per)|time_ratio")
TIMING_UNITS = {"us", "µs", "ms", "s", "frames/s", "samples/s"}


def is_timing_pointer(pointer):
    return bool(TIMING_KEY.search(pointer.rsplit("/", 1)[-1]))


def is_timing_target(value):
    """A target row (under /targets) whose unit is a time or a rate."""
    return isinstance(value, dict) and "target" in value and value.get("unit") in TIMING_UNITS


def numbers_equal(a, b, rel_tol):
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if a is None or b is None:
        return a is b
    if math.isnan(a) and math.isnan(b):
        return True
    if rel_tol == 0:
        return a == b
    return math.isclose(a, b, rel_tol=rel_tol, abs_tol=0.0)


def walk(a, b, pointer, out, opts):
    if pointer in PROVENANCE or is_timing_pointer(pointer) or any(r.search(pointer) for r in opts.ignore):
        return
    if is_timing_target(a) and is_timing_target(b):
        return
    if isinstance(a, dict) and isinstance(b, dict):
        timed = any(TIMING_KEY.search(str(k)) for k in a)
        for k in sorted(set(a) | set(b)):
            child = pointer + "/" + str(k).replace("~", "~0").replace("/", "~1")
            if timed and k == "target_met":  # whether a measured time met its target
                continue
            if k not in a or k not in b:
                if not (is_timing_pointer(child) or any(r.search(child) for r in opts.ignore)):
                    out.append(f"{child}: only in {'after' if k not in a else 'before'}")
                continue
            walk(a[k], b[k], child, out, opts)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{pointer}: {len(a)} elements before, {len(b)} after")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            walk(x, y, f"{pointer}/{i}", out, opts)
    elif isinstance(a, (int, float, type(None))) and isinstance(b, (int, float, type(None))):
        if not numbers_equal(a, b, opts.rel_tol):
            out.append(f"{pointer}: {a!r} before, {b!r} after")
    elif a != b:
        out.append(f"{pointer}: {a!r} before, {b!r} after")


def load(path):
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"diff-metrics: cannot read {path}: {e}")
    if not isinstance(data, dict) or data.get("format") != "handfit.report_metrics/1":
        sys.exit(f"diff-metrics: {path} is not a handfit.report_metrics/1 file")
    return data


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("before")
    parser.add_argument("after")
    parser.add_argument("--rel-tol", type=float, default=0.0, help="relative tolerance for numbers (default 0)")
    parser.add_argument("--ignore", action="append", default=[], type=re.compile,
                        help="also ignore JSON pointers matching this regex (repeatable)")
    opts = parser.parse_args()
    if not (opts.rel_tol >= 0 and math.isfinite(opts.rel_tol)):
        sys.exit(f"diff-metrics: --rel-tol {opts.rel_tol} must be >= 0 and finite")
    before, after = load(opts.before), load(opts.after)
    out = []
    walk(before, after, "", out, opts)
    for line in out:
        print(line)
    print(f"diff-metrics: {len(out)} difference(s)" if out else "diff-metrics: equal (timings aside)",
          file=sys.stderr)
    return 1 if out else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except SystemExit as e:
        if isinstance(e.code, str):
            print(e.code, file=sys.stderr)
            sys.exit(2)
        raise
