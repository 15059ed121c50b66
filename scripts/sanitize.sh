#!/usr/bin/env bash
# The sanitizer and fuzz job: builds handfit with clang-14, AddressSanitizer and
# UndefinedBehaviorSanitizer (plus libFuzzer coverage) in its own folder, runs a subset of the
# tests under them, and runs every fuzzer briefly on its seed corpus (scripts/fuzz.sh).
# Any sanitizer report fails the run.
#   scripts/sanitize.sh [--cli] [BUILD] [FUZZ_SECONDS]      (default BUILD: build-asan)
# Without FUZZ_SECONDS (what CI runs), each fuzzer tries FUZZ_RUNS inputs (default 4000, a few
# seconds each) from random seed FUZZ_SEED (default 1): the same tree fuzzes the same inputs, so a
# finding reproduces. With it, each fuzzer runs that many seconds on its growing corpus.
#
# The default subset (what CI runs, sized for its 2 cores): the unit tests of the parsers and
# file IO a user's input reaches (marker sets and JSON Lines, JSON parsing and quoting, output
# files, hand and pose files, calibration files, scene and rig files, dataset configs, tar, layout
# and PNG codecs, the fitter's marker plausibility check); CTest's replay of each fuzzer's seeds
# and regression inputs (fuzz/TARGET); and the bad-input catalogue (tests/apps/bad_inputs.py:
# every row of docs/bad-inputs.md through the sanitized CLI). The catalogue's fixtures are made by
# the normal build's CLI (HANDFIT_FIXTURE_CLI, default build/bin/handfit, which CI's `make test`
# builds first): under ASan at -O0 the two-sample dataset the verify and merge rows need takes
# over 3 minutes to render. Without that CLI those 10 rows are left out (--skip-gl).
# --cli (a developer's run) adds the CLI tests (fit, detect, outputs, the pose CLI suites) and the
# core, hand, vision and scenes unit tests that do not render, but not the two batches of
# thousands of fits (below).
#
# What keeps the build short (the job's longest step; docs/testing.md has the measurements): -O0
# (an -O1 compile of the same code under ASan + UBSan takes twice the CPU time), coverage feedback
# only in the libraries that parse what the fuzzers feed (HANDFIT_FUZZ_COVERAGE: it adds a third
# to a compile; the fitter, renderer, reports, CLI and tests run without it), no Python module and
# no benchmarks.
# Left out in both: the fitter's accuracy suites (fitter_test, tracker_test, ray_refine_test),
# four of whose tests miss their bounds when built by clang without GCC's -O2 (another compiler's
# floating-point contraction and inlining move a result past a bound set at measured + margin; the
# bounds are not loosened for it). The rendering, report and Python suites run in the normal
# build only: an OSMesa render under ASan is ~10x slower, and the Python module would need the
# sanitizer runtime preloaded into the interpreter.
set -euo pipefail
cd "$(dirname "$0")/.."
with_cli=0
if [ "${1:-}" = "--cli" ]; then with_cli=1; shift; fi
build=${1:-build-asan}
fuzz_seconds=${2:-}
jobs=$(nproc)
launcher=()
command -v ccache >/dev/null 2>&1 && launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
coverage="handfit_core;handfit_hand;handfit_vision;handfit_scenes;handfit_dataset"
start=$(date +%s)
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
      -DCMAKE_CXX_FLAGS_RELEASE="-O0 -gline-tables-only" -DCMAKE_C_FLAGS_RELEASE="-O0 -gline-tables-only" \
      -DHANDFIT_ASAN=ON -DHANDFIT_UBSAN=ON -DHANDFIT_FUZZ=ON -DHANDFIT_FUZZ_COVERAGE="$coverage" \
      -DHANDFIT_WERROR=ON -DHANDFIT_TESTS_NEED_CLI=OFF \
      -DHANDFIT_BUILD_PYTHON=OFF -DHANDFIT_BUILD_BENCH=OFF "${launcher[@]}" >/dev/null
fuzzers=$(cut -d' ' -f1 "$build/fuzz/seeds.txt")
# Test executables, and the CTest names selected from them ("stage/file_test." or one suite).
targets=(handfit core_marker_set_test core_output_file_test core_json_io_test hand_hand_shape_test hand_pose_io_test
         vision_calibration_io_test vision_storage_syntax_test scenes_scene_test dataset_dataset_config_test
         dataset_tar_io_test dataset_output_layout_test dataset_png_codec_test fitter_marker_plausibility_test)
selected='core/(marker_set|output_file|json_io)_test\.|hand/hand_shape_test\.|hand/pose_io_test\.(Gestures|LoadGesture|PoseFromJson)\.'
selected+='|vision/(calibration_io|storage_syntax)_test\.|scenes/scene_test\.|dataset/(dataset_config|tar_io|output_layout|png_codec)_test\.'
selected+='|fitter/marker_plausibility_test\.|fuzz/'
if [ $with_cli = 1 ]; then
  targets+=(core_camera_test hand_kinematics_test hand_hand_pose_test fitter_cmd_fit_test
            vision_triangulation_test vision_marker_detection_test vision_cmd_detect_test scenes_marker_noise_test
            apps_output_cli_test)
  selected+='|core/camera_test\.|hand/(kinematics|hand_pose|pose_io)_test\.|fitter/cmd_fit_test\.'
  selected+='|vision/(triangulation|marker_detection|cmd_detect)_test\.|scenes/marker_noise_test\.|apps/output_cli_test\.'
fi
# shellcheck disable=SC2086  # the fuzzer names are words
cmake --build "$build" -j "$jobs" --target "${targets[@]}" $fuzzers
echo "sanitize: built in $(( $(date +%s) - start )) s; CPU time (user, system) of the shell, then of its commands:"
times
# halt_on_error: the first report fails the test that shows it.
export ASAN_OPTIONS=halt_on_error=1:detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export LSAN_OPTIONS=suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0
# The tests' folders in the build's own temporary folder, not shared with another tree's run.
TMPDIR=$build/tmp
[[ $build = /* ]] || TMPDIR=$PWD/$build/tmp
export TMPDIR
mkdir -p "$TMPDIR"
# A mesh, not a parser: over 60 s of CPU time at -O0 under ASan (6 s at -O1); the normal build runs it.
excluded='hand/hand_shape_test\.LeftHand\.MeshIsTheMirroredRightMesh'
# --cli: the two batches of thousands of fits ran 2 to over 24 minutes each at -O0 under ASan; they
# test throughput and memory, which the normal build measures, not parsing.
if [ $with_cli = 1 ]; then
  excluded+='|fitter/cmd_fit_test\.CmdFit\.BatchOfThousandsOfHumanProportionedHandsNeverCrashesOrNaNs'
  excluded+='|apps/output_cli_test\.CliOutput\.BatchMemoryDoesNotGrowWithTheNumberOfLines'
fi
(cd "$build" && ctest --output-on-failure -j "$jobs" -R "^(${selected})" -E "^(${excluded})$")
fixture_cli=${HANDFIT_FIXTURE_CLI:-build/bin/handfit}
catalogue=(python3 tests/apps/bad_inputs.py --cli "$build/bin/handfit" --doc docs/bad-inputs.md)
if [ -x "$fixture_cli" ]; then
  catalogue+=(--fixture-cli "$fixture_cli")
else
  echo "sanitize: no $fixture_cli (a normal build's CLI) for the fixtures: the dataset rows are left out"
  catalogue+=(--skip-gl)
fi
"${catalogue[@]}"
echo "sanitize: tests done at $(( $(date +%s) - start )) s"
times
if [ -n "$fuzz_seconds" ]; then
  scripts/fuzz.sh "$fuzz_seconds" "$build"
else
  FUZZ_RUNS=${FUZZ_RUNS:-4000} scripts/fuzz.sh 0 "$build"
fi
echo "sanitize: done in $(( $(date +%s) - start )) s; CPU time (user, system) of the shell, then of its commands:"
times
