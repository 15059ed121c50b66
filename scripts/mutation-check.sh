#!/usr/bin/env bash
# A hand-run mutation check: applies one small fault at a time to a central function (a flipped
# sign, a dropped term), rebuilds the test executables that should notice, runs them, prints which
# tests failed, and restores the source. A mutant no test kills is a gap in the suite.
#   scripts/mutation-check.sh [BUILD]        (default: build; configured and built already)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}

# mutate NAME FILE OLD NEW TEST_TARGETS...: OLD must occur exactly once in FILE.
mutate() {
  local name=$1 file=$2 old=$3 new=$4
  shift 4
  local backup
  backup=$(mktemp)
  cp "$file" "$backup"
  trap 'cp "$backup" "$file"' RETURN
  python3 - "$file" "$old" "$new" <<'PY'
import sys
path, old, new = sys.argv[1:4]
text = open(path).read()
if text.count(old) != 1:
    sys.exit(f"mutation-check: {path}: expected one occurrence of {old!r}")
open(path, "w").write(text.replace(old, new))
PY
  cmake --build "$build" -j "$(nproc)" --target "$@" >/dev/null
  local report="" target failed
  for target in "$@"; do
    failed=$("$build/tests/$target" 2>&1 | grep -E '^\[  FAILED  \] [A-Za-z].*\(' | sed 's/^\[  FAILED  \] //; s/ (.*//' || true)
    report+=" $target: $(grep -c . <<<"$failed" || true) failed${failed:+ (${failed//$'\n'/, })};"
  done
  echo "$name:$report"
}

mutate "DIP coupling dropped (DIP = PIP)" fitter/finger_fit.cc \
  "model_.constraints().dip_from_pip * t3}" "t3}" fitter_fitter_test fitter_refine_test
mutate "DLT: sign of the y row flipped" vision/triangulation.cc \
  "normalized[i].y() * p.row(2) - p.row(1);" "normalized[i].y() * p.row(2) + p.row(1);" \
  vision_triangulation_test vision_stereo_markers_test
mutate "DLT: row scaling removed" vision/triangulation.cc \
  "    if (n > 0) a.row(r) /= n;" "    (void)n;" vision_triangulation_test vision_stereo_markers_test
mutate "alignment measure U signed (abs dropped)" fitter/wrist_fit.cc \
  "u += weight_[i] * std::abs(cross12_[i].dot(v3)) / n;" "u += weight_[i] * cross12_[i].dot(v3) / n;" \
  fitter_fitter_test fitter_rotation_independence_test
mutate "tip marker offset dropped" hand/kinematics.cc \
  "const Eigen::Vector3d offset(model.TipMarkerOffsetMm(), 0.0, 0.0);" "const Eigen::Vector3d offset(0.0, 0.0, 0.0);" \
  hand_kinematics_test fitter_fitter_test
# Leave the build matching the restored sources.
cmake --build "$build" -j "$(nproc)" --target fitter_fitter_test fitter_refine_test vision_triangulation_test \
  vision_stereo_markers_test fitter_rotation_independence_test hand_kinematics_test >/dev/null
