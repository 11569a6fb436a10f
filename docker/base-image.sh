#!/usr/bin/env bash
# Makes the base image every socnav image starts FROM, without any registry: a minimal Debian 12 root
# (debootstrap --variant=minbase) imported as local/bookworm:base. Skips the work when the image exists.
#   bash docker/base-image.sh [DOCKER]      (DOCKER: the docker CLI to use, default `docker`; needs root)
set -euo pipefail
docker=${1:-docker}
image=local/bookworm:base
if "$docker" image inspect "$image" >/dev/null 2>&1; then
  echo "base-image: $image present"
  exit 0
fi
command -v debootstrap >/dev/null || { echo "base-image: debootstrap missing (apt-get install debootstrap)" >&2; exit 1; }
mirror=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
root=$(mktemp -d /var/tmp/socnav-bookworm-XXXXXX)
trap 'rm -rf "$root"' EXIT
echo "base-image: debootstrap --variant=minbase bookworm from $mirror"
debootstrap --variant=minbase bookworm "$root" "$mirror" >/dev/null
rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/*
tar -C "$root" -c . | "$docker" import - "$image" >/dev/null
echo "base-image: $image made"
