#!/bin/sh
# shellcheck disable=SC2086  # package lists are split into words on purpose (set -f: no globs)
# Install every Debian package decosim needs to build, test, fuzz and benchmark,
# then the live view's page's npm package (uPlot, pinned by web/package-lock.json)
# into web/node_modules, which the build embeds into the binary.
#
# Skips what is installed already (dpkg-query), runs `apt-get update` only when
# something must be installed, and works as root (CI) or through sudo.  Safe to run
# again and again: with everything present it does nothing and prints nothing.
# npm (with node) must be there already when web/node_modules needs installing.
#
#   sh scripts/install-deps.sh            install what is missing
#   sh scripts/install-deps.sh --list     print the package list and exit
#   sh scripts/install-deps.sh --check    exit 1 (listing them) if any are missing
set -euf

# Keep this list in step with DESIGN section 8: it grows with the project.
PACKAGES="
cmake make gcc clang libclang-rt-14-dev pkg-config
liblapacke-dev libopenblas-dev libarpack2-dev libjansson-dev libcmocka-dev libmetis-dev
libsuitesparse-dev libopenmpi-dev openmpi-bin libomp-14-dev
libplplot-dev plplot-driver-cairo fonts-dejavu-core libdouble-conversion-dev libslicot-dev
libmicrohttpd-dev chromium man-db
python3 python3-mpmath python3-numpy python3-scipy
hyperfine
"

missing() {
  for p in $PACKAGES; do
    # Status "install ok installed" is the only state that counts as present.
    s=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
    [ "$s" = "install ok installed" ] || printf '%s\n' "$p"
  done
}

WEB=$(cd "$(dirname "$0")/.." && pwd)/web

# The uPlot version web/package-lock.json pins, and the one in web/node_modules
# ("" when none is installed).
uplot_locked() {
  sed -n '/"node_modules\/uplot"/,/}/s/.*"version": *"\([^"]*\)".*/\1/p' \
    "$WEB/package-lock.json" | head -n 1
}
uplot_installed() {
  sed -n 's/.*"version": *"\([^"]*\)".*/\1/p' "$WEB/node_modules/uplot/package.json" \
    2>/dev/null | head -n 1
}
web_missing() { [ "$(uplot_installed)" != "$(uplot_locked)" ]; }

# npm ci installs exactly what the lock file pins; it runs only when
# web/node_modules lacks that version, so that a second run does nothing.
web_deps() {
  web_missing || return 0
  if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
    echo "install-deps: node and npm are missing: they install uPlot $(uplot_locked) into" \
         "web/node_modules, which the build needs (the live view's page)." >&2
    echo "install-deps: install Node.js (18 or later) with npm, then run: npm ci --prefix web" >&2
    exit 1
  fi
  echo "install-deps: npm ci in web/ (uPlot $(uplot_locked))"
  npm ci --prefix "$WEB" --no-audit --no-fund
}

case "${1:-}" in
  --list) printf '%s\n' $PACKAGES; exit 0 ;;
  --check)
    m=$(missing)
    rc=0
    [ -z "$m" ] || { echo "missing packages:" $m >&2; rc=1; }
    if web_missing; then
      echo "missing: uPlot $(uplot_locked) in web/node_modules (npm ci --prefix web)" >&2
      rc=1
    fi
    exit $rc ;;
  "") ;;
  *) echo "usage: $0 [--list|--check]" >&2; exit 2 ;;
esac

need=$(missing)
if [ -z "$need" ]; then
  web_deps
  exit 0
fi

if [ "$(id -u)" -eq 0 ]; then
  SUDO=
elif command -v sudo >/dev/null 2>&1; then
  SUDO="sudo"
else
  echo "install-deps: need root or sudo to install:" $need >&2
  exit 1
fi

echo "install-deps: installing" $need
export DEBIAN_FRONTEND=noninteractive
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $need

# After the packages: node and npm may have come with them.
web_deps
