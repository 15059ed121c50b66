#!/usr/bin/env bash
# Checks the C++ lines a change touches: formatting against .clang-format (clang-format-diff)
# and lint against .clang-tidy (clang-tidy-diff, on the .cc files of BUILD's
# compile_commands.json). Exit 1 with the offending lines, 0 when clean.
#   scripts/check-style.sh [BASE] [BUILD]
# BASE: the commit the change starts from (default HEAD~1; before landing: main). BUILD: a
# configured build folder (default build). Fix the format with
#   git diff -U0 --no-color BASE -- '*.cc' '*.h' | clang-format-diff -p1 -i
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:-HEAD~1}
build=${2:-build}
mapfile -t files < <(git diff --name-only --diff-filter=ACMR "$base" -- '*.cc' '*.h')
if [ ${#files[@]} -eq 0 ]; then
  echo "check-style: no C++ file changed since $base"
  exit 0
fi
status=0
format=$(git diff -U0 --no-color "$base" -- "${files[@]}" | clang-format-diff -p1)
if [ -n "$format" ]; then
  echo "$format"
  echo "check-style: the lines above are not formatted as .clang-format says" >&2
  status=1
fi
if [ ! -f "$build/compile_commands.json" ]; then
  echo "check-style: $build/compile_commands.json missing (configure first); lint skipped" >&2
  exit 1
fi
# The Python module is compiled with GCC's -fno-fat-lto-objects (pybind11's LTO), which
# clang's driver rejects as an error unless told to ignore it; the same for GCC-only warning
# flags (reports/ builds with -Wno-restrict).
# The tests' precompiled header is GCC's, which clang cannot read: lint from a copy of the
# compile database without it (every test file includes what it uses).
# A unity build (HANDFIT_UNITY) lists its batch files, not the sources: each batch's entry is
# given back to the sources it includes.
db=$(mktemp -d)
trap 'rm -rf "$db"' EXIT
python3 - "$build/compile_commands.json" "$db/compile_commands.json" <<'PY'
import json, re, sys
entries = []
for e in json.load(open(sys.argv[1])):
    e["command"] = re.sub(r" -Winvalid-pch| -include \S*cmake_pch\.hxx", "", e["command"])
    if not re.search(r"/Unity/unity_\d+_cxx\.cxx$", e["file"]):
        entries.append(e)
        continue
    for source in re.findall(r'^#include "(.+)"$', open(e["file"]).read(), re.M):
        entries.append(dict(e, file=source, command=e["command"].replace(e["file"], source)))
json.dump(entries, open(sys.argv[2], "w"))
PY
lint=$(git diff -U0 --no-color "$base" -- "${files[@]}" |
       clang-tidy-diff-14.py -p1 -path "$db" -quiet -j "$(nproc)" -iregex '.*\.cc' \
         -extra-arg=-Wno-ignored-optimization-argument -extra-arg=-Wno-unknown-warning-option 2>&1 || true)
if grep -qE "(warning|error): " <<<"$lint"; then
  grep -E -A3 "(warning|error): " <<<"$lint"
  echo "check-style: clang-tidy found the problems above (.clang-tidy)" >&2
  status=1
fi
[ $status -eq 0 ] && echo "check-style: ${#files[@]} changed C++ file(s) since $base are formatted and lint-clean"
exit $status
