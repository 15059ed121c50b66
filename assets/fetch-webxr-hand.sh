#!/usr/bin/env bash
# Fetches the WebXR generic hand meshes (MIT licence, github.com/immersive-web/webxr-input-profiles)
# from the npm package @webxr-input-profiles/assets@1.0.20 with `npm pack`, into
# assets/external/webxr-generic-hand/{left,right}.glb. Never committed (assets/external/ is
# git-ignored). Idempotent: does nothing when both files are present.
set -euo pipefail

readonly PACKAGE="@webxr-input-profiles/assets@1.0.20"
readonly TARBALL="webxr-input-profiles-assets-1.0.20.tgz"
readonly SHA1="54b31d7b58f36216e3f246a139def54e7dd572a3"  # npm view ... dist.shasum
readonly HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
readonly EXTERNAL="${HERE}/external"
readonly DEST="${EXTERNAL}/webxr-generic-hand"

if [[ -f "${DEST}/left.glb" && -f "${DEST}/right.glb" ]]; then
  echo "fetch-webxr-hand: ${DEST}/{left,right}.glb already present"
  exit 0
fi
# shellcheck source=assets/npm-pack.sh
source "${HERE}/npm-pack.sh"
npm_pack_verified "${PACKAGE}" "${TARBALL}" "${SHA1}" "${EXTERNAL}"

tmp="$(mktemp -d)"
trap 'rm -rf "${tmp}"' EXIT
tar -xzf "${EXTERNAL}/${TARBALL}" -C "${tmp}" \
  package/dist/profiles/generic-hand/left.glb package/dist/profiles/generic-hand/right.glb \
  package/LICENSE.md 2>/dev/null ||
  tar -xzf "${EXTERNAL}/${TARBALL}" -C "${tmp}" \
    package/dist/profiles/generic-hand/left.glb package/dist/profiles/generic-hand/right.glb
mkdir -p "${DEST}"
cp "${tmp}/package/dist/profiles/generic-hand/left.glb" "${tmp}/package/dist/profiles/generic-hand/right.glb" "${DEST}/"
[[ -f "${tmp}/package/LICENSE.md" ]] && cp "${tmp}/package/LICENSE.md" "${DEST}/"
echo "fetch-webxr-hand: wrote ${DEST}/{left,right}.glb"
