#!/usr/bin/env bash
# Stop the cluster of slurm_up.sh: its slurmd, slurmctld and munged, and remove its
# slurm.conf and state. Does nothing to a slurm.conf that slurm_up.sh did not write.
set -uo pipefail

CONF=/etc/slurm/slurm.conf
MARK="# written by sgdstat tests/cluster/slurm_up.sh"

if [ ! -e "$CONF" ] || ! grep -qF "$MARK" "$CONF"; then
    echo "slurm_down: no cluster of slurm_up.sh here"; exit 0
fi
for pidfile in /run/slurmd.pid /run/slurmctld.pid /run/munge/munged.pid; do
    if [ -s "$pidfile" ]; then
        kill "$(cat "$pidfile")" 2>/dev/null || true
    fi
done
for _ in $(seq 20); do
    [ -s /run/slurmctld.pid ] && kill -0 "$(cat /run/slurmctld.pid)" 2>/dev/null || break
    sleep 0.5
done
rm -f "$CONF" /run/slurmd.pid /run/slurmctld.pid
rm -rf /var/lib/slurm/slurmctld/* /var/lib/slurm/slurmd/*
echo "slurm_down: stopped"
