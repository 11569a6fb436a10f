#!/bin/sh
# The services of docker-compose.yml, one image: `slurmctld`, `slurmd`, `socnavd [flags]`.
# Every service runs munged with the cluster's key, which the first service to start makes on the shared
# `munge` volume (never in the image, never in the repository); the others wait for it.
set -eu
role=${1:?usage: socnav-entrypoint slurmctld|slurmd|socnavd [args]}
shift
shared=/run/munge-key
mkdir -p "$shared" /var/log/slurm /var/spool/slurmctld /var/spool/slurmd
if [ "$role" = slurmctld ] && [ ! -s "$shared/munge.key" ]; then
  mungekey --create --keyfile="$shared/munge.key.tmp" && mv "$shared/munge.key.tmp" "$shared/munge.key"
fi
i=0
until [ -s "$shared/munge.key" ]; do
  i=$((i + 1))
  [ $i -gt 120 ] && { echo "socnav-entrypoint: no munge key on the munge volume after 60 s" >&2; exit 1; }
  sleep 0.5
done
install -o munge -g munge -m 0400 "$shared/munge.key" /etc/munge/munge.key
mkdir -p /run/munge && chown munge:munge /run/munge
runuser -u munge -- munged
case "$role" in
  slurmctld)
    exec slurmctld -D -i ;;
  slurmd)
    # The node's name is its container hostname (node1, node2).
    exec slurmd -D -N "$(hostname -s)" ;;
  socnavd)
    exec socnavd "$@" ;;
  *)
    exec "$role" "$@" ;;
esac
