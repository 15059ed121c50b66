#!/usr/bin/env bash
# Installs every Debian package that handfit's build, tests and reports need.
# Idempotent: when all packages are present it does nothing (no apt-get update either).
#   scripts/install-deps.sh            the build, tests, benchmarks and reports
#   scripts/install-deps.sh cluster    also Slurm and munge, for the one-node cluster test (make test-cluster)
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config git
  ninja-build            # the build generator `make` configures when it is installed (Makefile)
  mold                   # the linker (HANDFIT_LINKER=auto): links the ~80 executables faster than GNU ld
  python3                # scripts/diff-metrics.py (tested), tests/reports/make_thresholds.py
  clang-format clang-tidy  # scripts/check-style.sh: format and lint of the lines a change touches
  clang libclang-rt-14-dev # scripts/sanitize.sh: clang-14 with ASan, UBSan and libFuzzer
  libeigen3-dev          # linear algebra, fixed-size geometry
  libglm-dev             # GL-side matrices inside renderer/
  libosmesa6-dev         # headless software OpenGL
  libopencv-dev          # detection, calibration I/O, triangulation, PNG I/O
  libassimp-dev          # mesh export/import (glTF 2.0, OBJ)
  assimp-utils           # assimp's own CLI, used to cross-check exported files
  libgtest-dev libgmock-dev
  libbenchmark-dev
  nlohmann-json3-dev     # JSON files (poses, markers, results, metrics)
  libcli11-dev           # command-line parsing
  libssl-dev             # SHA-256 of dataset files (OpenSSL EVP)
  libdeflate-dev         # dataset PNG encoding (deflate ~3x faster than zlib's, standard output)
  libpng-dev             # PNG decoding that reports a corrupt file instead of printing on stderr
  libyaml-dev libxml2-dev  # calibration files checked by strict parsers before OpenCV reads them
  libwebp-dev            # animated WebP of rendered sequences (render --sequence; libwebpmux, libwebpdemux)
  libceres-dev           # nonlinear least squares (refined, generic fitters)
  gnuplot-nox            # report figures (pngcairo terminal)
  chromium               # headless check of the HTML report
  python3-yaml           # check of the Kubernetes manifests (tests/cluster/k8s_manifests_test.py)
  python3-dev pybind11-dev python3-pybind11   # the Python module (python/)
  python3-numpy python3-pytest                # its arrays and its tests
)

for group in "$@"; do
  case "$group" in
    cluster) PACKAGES+=(slurm-wlm munge) ;;  # slurmctld, slurmd, sbatch/sacct; munged authenticates them
    *) echo "install-deps: unknown group '$group' (known: cluster)" >&2; exit 2 ;;
  esac
done

missing=()
# npm (for the WebXR hand asset) ships with the machine's Node.js; Debian's npm would conflict with it.
command -v npm >/dev/null 2>&1 || PACKAGES+=(npm)
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
