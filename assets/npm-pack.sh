# Sourced by the assets/fetch-*.sh scripts: fetches one npm package's tarball with `npm pack`
# (the npm registry is the only network they use) and checks its SHA-1 against the registry's
# dist.shasum, so a changed or corrupt tarball is never unpacked.
#   npm_pack_verified PACKAGE@VERSION TARBALL SHA1 DIR   -> DIR/TARBALL, or exit 1 naming the problem
npm_pack_verified() {
  local package="$1" tarball="$2" sha1="$3" dir="$4" who
  who="$(basename "$0" .sh)"
  command -v npm >/dev/null || { echo "${who}: npm not found (apt-get install npm)" >&2; exit 1; }
  mkdir -p "${dir}"
  if [[ ! -f "${dir}/${tarball}" ]]; then
    (cd "${dir}" && npm pack --silent "${package}" >/dev/null)
  fi
  local actual
  actual="$(sha1sum "${dir}/${tarball}" | cut -d' ' -f1)"
  if [[ "${actual}" != "${sha1}" ]]; then
    echo "${who}: ${tarball} sha1 ${actual}, expected ${sha1}" >&2
    rm -f "${dir}/${tarball}"
    exit 1
  fi
}
