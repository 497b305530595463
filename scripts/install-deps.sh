#!/bin/sh
# shellcheck disable=SC2086  # package lists are split into words on purpose (set -f: no globs)
# Install every Debian package decosim needs to build, test, fuzz and benchmark.
#
# Skips what is installed already (dpkg-query), runs `apt-get update` only when
# something must be installed, and works as root (CI) or through sudo.  Safe to run
# again and again: with everything present it does nothing and prints nothing.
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
libplplot-dev plplot-driver-cairo fonts-dejavu-core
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

case "${1:-}" in
  --list) printf '%s\n' $PACKAGES; exit 0 ;;
  --check)
    m=$(missing)
    [ -z "$m" ] && exit 0
    echo "missing packages:" $m >&2
    exit 1 ;;
  "") ;;
  *) echo "usage: $0 [--list|--check]" >&2; exit 2 ;;
esac

need=$(missing)
[ -z "$need" ] && exit 0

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
