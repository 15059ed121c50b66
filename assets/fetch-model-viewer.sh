#!/usr/bin/env bash
# Fetches the 3-D viewer of the report page: Google's <model-viewer> web component (Apache-2.0,
# github.com/google/model-viewer), npm package @google/model-viewer@4.4.0, with `npm pack`, into
# assets/external/model-viewer/model-viewer-umd.min.js (+ LICENSE). Its UMD build is one classic
# script with three.js inside, so the page loads it with a plain <script src> from file://, where
# Chromium blocks module scripts. `handfit report` copies it next to the page when it is present.
# Never committed (assets/external/ is git-ignored). Idempotent: does nothing when present.
set -euo pipefail

readonly PACKAGE="@google/model-viewer@4.4.0"
readonly TARBALL="google-model-viewer-4.4.0.tgz"
readonly SHA1="236f6562880e78c05afba68f1196b5b1a9673522"  # npm view ... dist.shasum
readonly HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
readonly EXTERNAL="${HERE}/external"
readonly DEST="${EXTERNAL}/model-viewer"
readonly BUNDLE="model-viewer-umd.min.js"

if [[ -f "${DEST}/${BUNDLE}" ]]; then
  echo "fetch-model-viewer: ${DEST}/${BUNDLE} already present"
  exit 0
fi
# shellcheck source=assets/npm-pack.sh
source "${HERE}/npm-pack.sh"
npm_pack_verified "${PACKAGE}" "${TARBALL}" "${SHA1}" "${EXTERNAL}"

tmp="$(mktemp -d)"
trap 'rm -rf "${tmp}"' EXIT
tar -xzf "${EXTERNAL}/${TARBALL}" -C "${tmp}" "package/dist/${BUNDLE}" package/LICENSE
mkdir -p "${DEST}"
cp "${tmp}/package/dist/${BUNDLE}" "${tmp}/package/LICENSE" "${DEST}/"
rm -f "${EXTERNAL}/${TARBALL}"
echo "fetch-model-viewer: wrote ${DEST}/${BUNDLE}"
