#!/usr/bin/env bash
# The sanitizer and fuzz job: builds handfit with clang-14, AddressSanitizer and
# UndefinedBehaviorSanitizer (plus libFuzzer coverage) in its own folder, runs a subset of the unit
# tests and the bad-input catalogue (docs/bad-inputs.md) under them, and runs every fuzzer for a
# short time on its seed corpus (scripts/fuzz.sh). Any sanitizer report fails the run.
#   scripts/sanitize.sh [BUILD] [FUZZ_SECONDS]      (defaults: build-asan, 10)
# The subset: the stages' unit tests that do not render (core, hand, fitter, vision, scenes,
# dataset) and the CLI tests of apps/; the rendering, report and Python suites run in the normal
# build only (an OSMesa render under ASan is ~10x slower, and the Python module would need the
# sanitizer runtime preloaded into the interpreter).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build-asan}
fuzz_seconds=${2:-10}
jobs=$(nproc)
launcher=()
command -v ccache >/dev/null 2>&1 && launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
start=$(date +%s)
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
      -DCMAKE_CXX_FLAGS_RELEASE="-O1 -gline-tables-only" -DCMAKE_C_FLAGS_RELEASE="-O1 -gline-tables-only" \
      -DHANDFIT_ASAN=ON -DHANDFIT_UBSAN=ON -DHANDFIT_FUZZ=ON -DHANDFIT_WERROR=ON \
      -DHANDFIT_BUILD_PYTHON=OFF -DHANDFIT_BUILD_BENCH=OFF "${launcher[@]}" >/dev/null
tests=(core_camera_test core_marker_set_test core_output_file_test
       hand_pose_io_test hand_kinematics_test hand_hand_pose_test
       fitter_fitter_test fitter_ray_refine_test fitter_tracker_test fitter_cmd_fit_test fitter_marker_plausibility_test
       vision_calibration_io_test vision_triangulation_test vision_marker_detection_test vision_cmd_detect_test
       scenes_scene_test scenes_marker_noise_test
       dataset_dataset_config_test dataset_tar_io_test dataset_output_layout_test
       apps_output_cli_test)
# CTest names: the target's stage folder, a slash, the file ("fitter_cmd_fit_test" -> "fitter/cmd_fit_test.").
selected=""
for t in "${tests[@]}"; do selected+="${selected:+|}${t/_//}\\."; done
cmake --build "$build" -j "$jobs" --target handfit "${tests[@]}" \
      fuzz_markers fuzz_pose fuzz_scene fuzz_rig fuzz_dataset_config fuzz_calibration fuzz_palette fuzz_dataset_index
echo "sanitize: built in $(( $(date +%s) - start )) s"
# halt_on_error: the first report fails the test that shows it.
export ASAN_OPTIONS=halt_on_error=1:detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export LSAN_OPTIONS=suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0
(cd "$build" && ctest --output-on-failure -j "$jobs" -R "^(${selected}|apps/bad_inputs$|fuzz/)")
echo "sanitize: tests done at $(( $(date +%s) - start )) s"
scripts/fuzz.sh "$fuzz_seconds" "$build"
echo "sanitize: done in $(( $(date +%s) - start )) s"
