#!/usr/bin/env bash
# Runs every libFuzzer target of a fuzz build (scripts/sanitize.sh makes one) on a corpus made from
# its seeds (tests/fuzz/CMakeLists.txt lists them; the regression inputs of earlier findings are
# added too). A finding stops the run with exit 1; its input is kept as
# BUILD/fuzz/findings/TARGET/crash-* (or timeout-*, oom-*): add it to tests/fuzz/regressions/TARGET/
# and fix the parser.
#   scripts/fuzz.sh [SECONDS] [BUILD] [TARGET...]   (defaults: 10, build-asan, every target)
# Two budgets:
# - FUZZ_RUNS=N (what CI runs): each target tries N inputs from random seed FUZZ_SEED (default 1) on
#   a fresh corpus, so the same tree gives the same inputs, and a finding in CI reproduces.
# - otherwise SECONDS each, on the corpus in BUILD/fuzz/corpus/TARGET, which grows and is reused by
#   the next run: a developer's longer search (scripts/fuzz.sh 600 build-asan fuzz_markers).
# The targets run FUZZ_JOBS at a time (default: the number of cores).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-10}
runs=${FUZZ_RUNS:-}
seed=${FUZZ_SEED:-1}
build=${2:-build-asan}
shift $(( $# > 2 ? 2 : $# ))
seeds_file="$build/fuzz/seeds.txt"
[ -f "$seeds_file" ] || { echo "fuzz: $seeds_file missing: build with -DHANDFIT_FUZZ=ON (scripts/sanitize.sh)" >&2; exit 1; }
export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0}
# One target's run; returns 1 on a finding.
fuzz_target() {
  local target=$1 patterns=$2
  local corpus="$build/fuzz/corpus/$target" findings="$build/fuzz/findings/$target" budget
  if [ -n "$runs" ]; then
    corpus="$build/fuzz/corpus-runs/$target"
    rm -rf "$corpus"
    budget=(-runs="$runs" -seed="$seed")
  else
    budget=(-max_total_time="$seconds")
  fi
  mkdir -p "$corpus" "$findings"
  local globs g f
  IFS=';' read -r -a globs <<< "$patterns"
  for g in "${globs[@]}" "tests/fuzz/regressions/$target/*"; do
    for f in $g; do [ -f "$f" ] && cp "$f" "$corpus/seed-$(basename "$f")"; done
  done
  # A temporary folder of the run's own: what a target leaves in it is a finding too.
  local scratch="$findings/tmp"
  rm -rf "$scratch" && mkdir -p "$scratch"
  # -timeout: one input over 10 s is a hang; -rss_limit_mb: over 2 GB is a memory blow-up.
  if ! TMPDIR=$scratch "$build/fuzz/$target" "${budget[@]}" -timeout=10 -rss_limit_mb=2048 \
       -max_len=65536 -print_final_stats=1 -artifact_prefix="$findings/" "$corpus" > "$findings/log.txt" 2>&1; then
    echo "fuzz: $target: FINDING (input in $findings/, log below)" >&2
    tail -40 "$findings/log.txt" >&2
    return 1
  fi
  local left
  left=$(find "$scratch" -mindepth 1 -maxdepth 1 | head -3)
  if [ -n "$left" ]; then
    echo "fuzz: $target: FINDING: left files behind in its temporary folder: $left" >&2
    return 1
  fi
  local executed
  executed=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$findings/log.txt" | grep -o '[0-9]*$')
  if [ -n "$runs" ]; then
    echo "fuzz: $target: $executed runs from seed $seed, no finding"
  else
    echo "fuzz: $target: $executed runs in ${seconds} s, no finding"
  fi
}

# The targets run FUZZ_JOBS at a time (default: one per core; each libFuzzer run uses one).
jobs=${FUZZ_JOBS:-$(nproc)}
status=0
running=0
while read -r target patterns; do
  if [ $# -gt 0 ] && [[ " $* " != *" $target "* ]]; then continue; fi
  fuzz_target "$target" "$patterns" < /dev/null &
  running=$((running + 1))
  if [ $running -ge "$jobs" ]; then
    wait -n || status=1
    running=$((running - 1))
  fi
done < "$seeds_file"
while [ $running -gt 0 ]; do
  wait -n || status=1
  running=$((running - 1))
done
exit $status
