#!/usr/bin/env bash
# Installs everything socnav needs on Debian 12 (run as root). Safe to run again.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive

packages=(
  build-essential cmake pkg-config git ca-certificates curl
  libgtest-dev googletest
  libeigen3-dev libbox2d-dev
  libompl-dev libboost-serialization-dev libboost-filesystem-dev libboost-system-dev
  libtorch-dev libopenblas0-openmp
  libcpp-httplib-dev nlohmann-json3-dev libsqlite3-dev sqlite3
  libpng-dev
  nodejs npm chromium wrk
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# A Node.js from another source may already provide npm; do not fight it.
if command -v npm >/dev/null 2>&1; then
  filtered=()
  for p in "${missing[@]}"; do [[ $p == npm || $p == nodejs ]] || filtered+=("$p"); done
  missing=("${filtered[@]}")
fi
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  apt-get update -q
  apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "setup: all Debian packages present"
fi

# libtorch must use the OpenMP OpenBLAS, not netlib or pthread OpenBLAS (see README, "Performance").
blas=$(update-alternatives --query libblas.so.3-x86_64-linux-gnu 2>/dev/null | awk '/^Value:/{print $2}')
case "$blas" in
  *openblas-openmp*) ;;
  *) alt=$(update-alternatives --list libblas.so.3-x86_64-linux-gnu 2>/dev/null | grep openblas-openmp | head -n1 || true)
     [[ -n $alt ]] && update-alternatives --set libblas.so.3-x86_64-linux-gnu "$alt" ;;
esac
lapack_alt=$(update-alternatives --list liblapack.so.3-x86_64-linux-gnu 2>/dev/null | grep openblas-openmp | head -n1 || true)
[[ -n $lapack_alt ]] && update-alternatives --set liblapack.so.3-x86_64-linux-gnu "$lapack_alt" || true
echo "setup: done"
