#!/usr/bin/env bash
# Runs every libFuzzer target of a fuzz build (scripts/sanitize.sh makes one) for SECONDS each on
# a fresh corpus made from its seeds (tests/fuzz/CMakeLists.txt lists them; the regression inputs
# of earlier findings are added too). A finding stops the run with exit 1; its input is kept as
# BUILD/fuzz/findings/TARGET/crash-* (or timeout-*, oom-*): add it to tests/fuzz/regressions/TARGET/
# and fix the parser.
#   scripts/fuzz.sh [SECONDS] [BUILD] [TARGET...]   (defaults: 10, build-asan, every target)
# A developer's longer run: scripts/fuzz.sh 600 build-asan fuzz_markers (the corpus it grows is
# kept in BUILD/fuzz/corpus/TARGET and reused by the next run).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-10}
build=${2:-build-asan}
shift $(( $# > 2 ? 2 : $# ))
seeds_file="$build/fuzz/seeds.txt"
[ -f "$seeds_file" ] || { echo "fuzz: $seeds_file missing: build with -DHANDFIT_FUZZ=ON (scripts/sanitize.sh)" >&2; exit 1; }
export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0}
status=0
while read -r target patterns; do
  if [ $# -gt 0 ] && [[ " $* " != *" $target "* ]]; then continue; fi
  corpus="$build/fuzz/corpus/$target"
  findings="$build/fuzz/findings/$target"
  mkdir -p "$corpus" "$findings"
  IFS=';' read -r -a globs <<< "$patterns"
  for g in "${globs[@]}" "tests/fuzz/regressions/$target/*"; do
    for f in $g; do [ -f "$f" ] && cp "$f" "$corpus/seed-$(basename "$f")"; done
  done
  # -timeout: one input over 10 s is a hang; -rss_limit_mb: over 2 GB is a memory blow-up.
  if "$build/fuzz/$target" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
       -print_final_stats=1 -artifact_prefix="$findings/" "$corpus" > "$findings/log.txt" 2>&1; then
    echo "fuzz: $target: $(grep -o 'stat::number_of_executed_units: [0-9]*' "$findings/log.txt" | grep -o '[0-9]*$') runs in ${seconds} s, no finding"
  else
    echo "fuzz: $target: FINDING (input in $findings/, log below)" >&2
    tail -40 "$findings/log.txt" >&2
    status=1
  fi
done < "$seeds_file"
exit $status
