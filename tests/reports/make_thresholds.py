#!/usr/bin/env python3
"""Proposes tests/reports/report_thresholds.json from a quick report's metrics.json.

    build/bin/handfit report --out /tmp/q --quick --seed 1
    tests/reports/make_thresholds.py /tmp/q/metrics.json > tests/reports/report_thresholds.json

With --tighten-only OLD.json each bound is the tighter of OLD's and the proposed one (rows OLD
lacks are added): locks in what improved and loosens nothing that got worse, e.g.

    tests/reports/make_thresholds.py /tmp/q/metrics.json \
        --tighten-only tests/reports/report_thresholds.json > /tmp/t.json

Margin (docs/reports.md): errors max = measured * 1.10 + 0.05 (the metric's unit; for E, whose
target is 0.002, + 0.0005); accuracies min = measured - 2 percentage points. Only run this to set the bounds deliberately (a new metric, or
an improvement to lock in); never to make a failing test pass.
"""
import json
import sys

METHODS = ["paper", "exact", "refined", "generic"]


def pointers():
    out = []  # (pointer, kind, e2e)
    for k in ["paper_mean_deg", "paper_max_deg", "exact_max_deg"]:
        out.append(("/sections/fig13/all/" + k, "max", False))
    for m in METHODS:
        for level in ["L2.5mm", "L5.0mm", "L7.5mm"]:
            for q in ["wrist_max_deg", "little_max_deg"]:
                for stat in (["median", "p95", "max"] if level == "L7.5mm" else ["p95"]):
                    out.append((f"/sections/noise/{m}/{level}/{q}/{stat}", "max", False))
        if m == "refined":  # the literal protocol (one fixed pose per gesture), the nine pooled
            for q in ["wrist_max_deg", "little_max_deg"]:
                for stat in ["median", "p95", "max"]:
                    out.append((f"/sections/noise/fixed_gesture/{m}/L7.5mm/all/{q}/{stat}", "max", False))
        if m == "refined":  # the oracles beside refined (true fingers given / true wrist given)
            for q in ["wrist_max_deg/fingers_given", "little_max_deg/wrist_given"]:
                out.append((f"/sections/noise/given_half/L7.5mm/{q}/p95", "max", False))
        out.append((f"/sections/fig15/{m}/L0.0mm/final_E_summary/max", "max", False))
        for level in ["L0.0mm", "L5.0mm"]:
            out.append((f"/sections/gestures/{m}/{level}/accuracy_percent", "min", False))
        out.append((f"/sections/e2e_accuracy/noise_free/{m}/E/mean", "max", True))
        out.append((f"/sections/e2e_accuracy/noise_free/{m}/finger_mean_deg/mean", "max", True))
        out.append((f"/sections/e2e_gestures/{m}/accuracy_percent", "min", True))
        # Not the default rig's gesture accuracy: a comparison on 18 quick instances from a view that
        # hides the palm marker, which moved by one instance (5.6 points) with unrelated vision edits.
        out.append((f"/sections/e2e_accuracy/report_rig_noise_free/{m}/E/mean", "max", True))
        out.append((f"/sections/e2e_accuracy/report_rig_noise_free/{m}/finger_mean_deg/mean", "max", True))
    # refined with the nine gestures as finger prior (docs/fitter.md, "Finger prior").
    v = "refined_gesture_prior"
    for q in ["wrist_max_deg", "little_max_deg"]:
        for stat in ["median", "p95", "max"]:
            out.append((f"/sections/noise/{v}/L7.5mm/{q}/{stat}", "max", False))
    for level in ["L0.0mm", "L5.0mm", "L7.5mm"]:
        out.append((f"/sections/gestures/{v}/{level}/accuracy_percent", "min", False))
    # The tracker (docs/fitter.md, "Tracking") on the tracking section's sequences.
    for level in ["L2.5mm", "L5.0mm", "L7.5mm"]:
        for q in ["wrist_max_deg", "little_max_deg", "finger_mean_deg"]:
            for stat in (["median", "p95"] if level == "L7.5mm" else ["p95"]):
                out.append((f"/sections/tracking/tracked/{level}/{q}/{stat}", "max", False))
    for q in ["wrist_max_deg", "finger_mean_deg"]:  # the wrist with a velocity, the fingers walking
        out.append((f"/sections/tracking/tracked_constant_velocity_wrist/L7.5mm/{q}/p95", "max", False))
    # The smoothed tracks (fitter/tracker.h SmoothTrack, FixedLagSmoother) on the same frames.
    for q in ["wrist_max_deg", "little_max_deg", "finger_mean_deg"]:
        for stat in ["median", "p95"]:
            out.append((f"/sections/tracking/tracked_smoothed/L7.5mm/{q}/{stat}", "max", False))
        for v in ["tracked_lag_5", "tracked_constant_velocity_smoothed"]:
            out.append((f"/sections/tracking/{v}/L7.5mm/{q}/p95", "max", False))
    # ... and on the other motion generators (7.5 mm), the filters and the smoothers compared there.
    for motion in ["spline_keys", "gesture_holds"]:
        for v in ["tracked", "tracked_constant_velocity_wrist", "tracked_smoothed",
                  "tracked_constant_velocity_smoothed"]:
            for q in ["wrist_max_deg", "finger_mean_deg"]:
                out.append((f"/sections/tracking/motion/{motion}/{v}/L7.5mm/{q}/p95", "max", False))
    # ... and end to end on rendered sequences (the quick run's tips are hidden from the first frame,
    # so only the seen fingers and the overall mean are guarded).
    for v in ["tracked", "tracked_smoothed", "refined_rays", "tracked_rays", "tracked_rays_smoothed"]:
        for q in ["finger_mean_deg/mean", "tip_seen_finger_deg/mean", "wrist_deg/mean"]:
            out.append((f"/sections/e2e_tracking/{v}/{q}", "max", True))
    for v in ["refined_rays", "tracked_rays_smoothed"]:  # the one-view tips (12 in the quick run)
        out.append((f"/sections/e2e_tracking/{v}/tip_one_view_finger_deg/mean", "max", True))
    # The silhouette refinement (docs/silhouette.md): run on the report's rig only.
    for q in ["E/mean", "finger_mean_deg/mean"]:
        out.append((f"/sections/e2e_accuracy/report_rig_noise_free/refined_silhouette/{q}", "max", True))
    # ... and on the rendered gestures (e2e_gestures' silhouette check, report's rig): not uniform
    # draws, so its uniform hidden-finger prior does not match them (docs/silhouette.md).
    gk = "/sections/e2e_gestures/silhouette_check/report_rig/refined_silhouette"
    out.append((f"{gk}/accuracy_percent", "min", True))
    out.append((f"{gk}/finger_mean_deg", "max", True))
    # Sampled hands (docs/hands.md): the calibrated hand's joints, on markers and end to end.
    for level in ["L0.0mm", "L5.0mm"]:
        for q in ["unmarked_joints_mm/mean", "keypoints_mm/mean"]:
            out.append((f"/sections/hands/markers/{level}/calibrated/{q}", "max", False))
    out.append(("/sections/hands/markers/L0.0mm/calibration/dimension_error_mm/median", "max", False))
    out.append(("/sections/hands/e2e/calibrated/unmarked_joints_mm/mean", "max", True))
    for cond in ["noise_free", "image_noise_5", "report_rig_noise_free"]:
        out.append((f"/sections/e2e_accuracy/{cond}/detection_px/mean", "max", True))
        out.append((f"/sections/e2e_accuracy/{cond}/triangulation_mm/mean", "max", True))
    return out


def is_error_rate(pointer):
    """E (Eq. 20) is dimensionless and its target is 0.002: a slack of 0.05 would never fail."""
    return pointer.endswith("/E/mean") or "/final_E_summary/" in pointer


def absolute_slack(pointer):
    return 0.0005 if is_error_rate(pointer) else 0.05


def get(metrics, pointer):
    node = metrics
    for token in pointer.strip("/").split("/"):
        node = node[token]
    return node


def tighten(rows, old_rows):
    """Each row's bound: the tighter of the proposed one and the old one for the same pointer."""
    old = {r["pointer"]: r for r in old_rows}
    for row in rows:
        before = old.get(row["pointer"])
        if before is None:
            continue
        if "max" in row and "max" in before:
            row["max"] = min(row["max"], before["max"])
        elif "min" in row and "min" in before:
            row["min"] = max(row["min"], before["min"])
    return rows


def main():
    args = sys.argv[1:]
    old_rows = None
    if "--tighten-only" in args:
        i = args.index("--tighten-only")
        old_rows = json.load(open(args[i + 1]))["thresholds"]
        del args[i:i + 2]
    metrics = json.load(open(args[0]))
    assert metrics["quick"] and metrics["seed"] == 1, "thresholds are for the quick run with seed 1"
    rows = []
    for pointer, kind, e2e in pointers():
        try:
            value = get(metrics, pointer)
        except KeyError:
            print(f"skipping {pointer}: not in metrics", file=sys.stderr)
            continue
        row = {"pointer": pointer, "measured": value}
        if kind == "max":
            row["max"] = round(value * 1.10 + absolute_slack(pointer), 6)
        else:
            row["min"] = round(min(100.0, value - 2.0), 6)
        if e2e:
            row["e2e"] = True
        rows.append(row)
    if old_rows is not None:
        rows = tighten(rows, old_rows)
    out = {
        "format": "handfit.report_thresholds/1",
        "version": 1,
        "seed": 1,
        "mode": "quick",
        "set_from": metrics["version"],
        "margin": "errors: max = measured * 1.10 + 0.05 (metric's unit; E of Eq. 20: + 0.0005); accuracies: min = measured - 2 points"
        + ("; tightened only: each bound the tighter of this and the previous file's" if old_rows is not None else ""),
        "thresholds": rows,
    }
    json.dump(out, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
