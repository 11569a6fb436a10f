#!/usr/bin/env bash
# Makes local/socnav-runtime:bookworm, the image every service of docker-compose.yml starts FROM, without any
# registry and without an apt run inside a container build:
#   1. a Debian 12 root from one `debootstrap --variant=minbase --include=slurmctld,slurmd,slurm-client,munge`
#      (Slurm's daemons load their plugins at run time, so they come as packages);
#   2. plus the shared libraries the host build's socnavd and socnav-worker load (their `ldd` closure:
#      libtorch, OpenMP OpenBLAS, Box2D, OMPL, httplib, SQLite, ...), copied from this host, which is the same
#      Debian 12 the executables were linked on. Installing libtorch1.13 as a package instead would bring its
#      whole dependency tree (~300 packages: OpenCV, FFmpeg, Qt, GDAL; about 1 GB) through dpkg, which takes
#      10 minutes and more on 2 loaded cores; the closure is the ~300 files actually loaded.
#
#   bash docker/base-image.sh [DOCKER] [BUILD]   (DOCKER: the docker CLI, default `docker`; BUILD: the build
#                                                 folder, default build; needs root; after the build)
#
# Both steps are cached as tarballs outside the repository (SOCNAV_IMAGE_CACHE, default /var/cache/socnav):
# step 1 by its package list and mirror, step 2 also by the names, sizes and dates of the libraries, so a later run
# (on a fresh Docker daemon too) only imports a tarball. Packages the host already has in
# /var/cache/apt/archives are hard-linked into the cache's debs/ folder instead of downloaded (debootstrap
# checks each one's checksum against the archive's index and fetches those that differ).
set -euo pipefail
docker=${1:-docker}
build=${2:-build}
image=local/socnav-runtime:bookworm
packages=slurmctld,slurmd,slurm-client,munge
mirror=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
cache=${SOCNAV_IMAGE_CACHE:-/var/cache/socnav}
say() { echo "base-image: $*"; }

# Step 1's tarball is named by what goes into it (bump the "root 1" when changing how it is made).
base_key=$(echo "root 2 $packages $mirror" | sha256sum | cut -c1-16)
base_tar=$cache/bookworm-slurm-$base_key.tar
for exe in "$build/server/socnavd" "$build/worker/socnav-worker"; do
  [[ -x $exe ]] || { echo "base-image: $exe missing: build socnav first (cmake --build $build --target socnavd socnav-worker)" >&2; exit 1; }
done
# The libraries to add: every one the executables load, as /usr/lib paths (the root is merged-/usr).
closure=$(ldd "$build/server/socnavd" "$build/worker/socnav-worker" |
  awk '$2 == "=>" && $3 ~ /^\// {print $3}' | sed -E 's#^/(usr/)?lib/#usr/lib/#' | sort -u)
[[ -n $closure ]] || { echo "base-image: ldd found no libraries for the executables" >&2; exit 1; }
if ldd "$build/server/socnavd" "$build/worker/socnav-worker" | grep -q 'not found'; then
  echo "base-image: a library of the executables is missing on this host:" >&2
  ldd "$build/server/socnavd" "$build/worker/socnav-worker" | grep 'not found' >&2
  exit 1
fi
runtime_key=$( (echo "runtime 1 $base_key"; cd / && stat -L -c '%n %s %Y' $closure) | sha256sum | cut -c1-16)
runtime_tar=$cache/socnav-runtime-$runtime_key.tar

if [[ $("$docker" image inspect "$image" --format '{{index .Config.Labels "socnav.runtime"}}' 2>/dev/null) == "$runtime_key" ]]; then
  say "$image present"
  exit 0
fi
mkdir -p "$cache"

# --- step 1: Debian 12 minbase + Slurm + munge ----------------------------------------------------------------
if [[ ! -s $base_tar ]]; then
  command -v debootstrap >/dev/null || { echo "base-image: debootstrap missing (apt-get install debootstrap)" >&2; exit 1; }
  rm -f "$cache"/bookworm-slurm-*.tar "$cache"/bookworm-slurm-*.files  # made by an older version of this script
  mkdir -p "$cache/debs"
  if compgen -G '/var/cache/apt/archives/*.deb' >/dev/null; then
    cp -l -n /var/cache/apt/archives/*.deb "$cache/debs/" 2>/dev/null || cp -n /var/cache/apt/archives/*.deb "$cache/debs/"
  fi
  root=$(mktemp -d /var/tmp/socnav-rootfs-XXXXXX)
  chmod 0755 "$root"  # it becomes /: mktemp's 0700 would keep every other user (munge) out of it
  log=$root.log
  # Whatever a failed run left mounted inside the root (proc, sys) goes before the root itself.
  trap '{ grep -o " $root/[^ ]*" /proc/mounts || true; } | sort -r | xargs -r -n1 umount -l; rm -rf "$root"' EXIT
  say "debootstrap --variant=minbase --include=$packages bookworm from $mirror"
  t0=$(date +%s)
  # Two stages, so that no package starts a service inside the root while it is configured (munge's would):
  # unpack, then configure everything behind a policy-rc.d that refuses service starts.
  fail() {
    tail -n 20 "$log" >&2
    [[ -f $root/debootstrap/debootstrap.log ]] && tail -n 30 "$root/debootstrap/debootstrap.log" >&2
    echo "base-image: debootstrap failed (log above, whole log in $log)" >&2
    exit 1
  }
  debootstrap --foreign --variant=minbase --include="$packages" --cache-dir="$cache/debs" bookworm "$root" "$mirror" \
    >"$log" 2>&1 || fail
  printf '#!/bin/sh\nexit 101\n' >"$root/usr/sbin/policy-rc.d"
  chmod 0755 "$root/usr/sbin/policy-rc.d"
  chroot "$root" /debootstrap/debootstrap --second-stage >>"$log" 2>&1 || fail
  rm -f "$root/usr/sbin/policy-rc.d" "$log"
  # munge's package made a key at install time: the cluster's key is made at first start
  # (docker/entrypoint.sh), never shipped in the image. Documentation and package lists are not run.
  rm -f "$root/etc/munge/munge.key"
  rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/* "$root"/usr/share/{doc,man,info}/*
  (cd "$root" && find usr/lib -maxdepth 2 \( -type f -o -type l \) -name '*.so*') | sort >"$base_tar.files.tmp"
  tar -C "$root" --numeric-owner -cf "$base_tar.tmp" .
  mv "$base_tar.files.tmp" "${base_tar%.tar}.files"
  mv "$base_tar.tmp" "$base_tar"
  say "Debian root made in $(($(date +%s) - t0)) s, cached in $base_tar ($(du -m "$base_tar" | cut -f1) MB)"
fi

# --- step 2: plus the executables' libraries -------------------------------------------------------------------
if [[ ! -s $runtime_tar ]]; then
  rm -f "$cache"/socnav-runtime-*.tar
  # The root's own copy wins where it has one (libc, libstdc++, ...: the same Debian 12 packages).
  add=$(comm -23 <(echo "$closure") "${base_tar%.tar}.files")
  cp "$base_tar" "$runtime_tar.tmp"
  # -h: a library's soname link is stored as the file it points to (libblas.so.3 is the OpenMP OpenBLAS
  # through this host's alternatives, as README "Performance notes" requires).
  (cd / && tar -h --owner=0 --group=0 --numeric-owner -rf "$runtime_tar.tmp" $add)
  mv "$runtime_tar.tmp" "$runtime_tar"
  say "added $(wc -l <<<"$add") libraries of the executables: $runtime_tar ($(du -m "$runtime_tar" | cut -f1) MB)"
fi
"$docker" import --change "LABEL socnav.runtime=$runtime_key" "$runtime_tar" "$image" >/dev/null
say "$image imported from $runtime_tar"
