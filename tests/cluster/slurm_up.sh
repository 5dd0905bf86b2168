#!/usr/bin/env bash
# Bring up a one-node SLURM cluster on this machine from Debian's packages (munge, slurmctld,
# slurmd; no accounting database): partition `debug` with this host's CPUs. Idempotent: a
# cluster that already answers is left as it is. Needs root. Undo with slurm_down.sh.
#   bash tests/cluster/slurm_up.sh && sinfo
set -euo pipefail

CONF=/etc/slurm/slurm.conf
MARK="# written by sgdstat tests/cluster/slurm_up.sh"

if command -v sinfo >/dev/null && sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
    echo "slurm_up: cluster already up"; sinfo; exit 0
fi
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends slurm-wlm munge
fi
if [ -e "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
    echo "slurm_up: $CONF exists and was not written by this script; not touching it" >&2
    exit 1
fi

# munge: the key of the Debian package (made at install), the daemon as user munge
[ -s /etc/munge/munge.key ] || { mungekey --create --force; chown munge:munge /etc/munge/munge.key; }
install -d -o munge -g munge -m 0755 /run/munge /var/log/munge /var/lib/munge
if ! munge -n >/dev/null 2>&1; then
    runuser -u munge -- /usr/sbin/munged
fi
munge -n | unmunge >/dev/null

host=$(hostname -s)
# the node as slurmd sees it, memory capped so the cluster does not promise the whole host
node=$(slurmd -C | head -1 | sed -E 's/RealMemory=([0-9]+)/RealMemory=MEM/')
mem=$(slurmd -C | sed -nE 's/.*RealMemory=([0-9]+).*/\1/p')
mem=$(( mem < 16000 ? mem : 16000 ))
install -d /var/lib/slurm/slurmctld /var/lib/slurm/slurmd /var/log/slurm
cat > "$CONF" <<CONF
$MARK
ClusterName=sgdstat-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=/var/lib/slurm/slurmctld
SlurmdSpoolDir=/var/lib/slurm/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
# no cgroups (containers): processes tracked through /proc, no task binding
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
# no slurmdbd: sacct asks slurmctld, which keeps finished jobs for MinJobAge seconds
AccountingStorageType=accounting_storage/none
MinJobAge=3600
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
MpiDefault=none
ReturnToService=2
${node/RealMemory=MEM/RealMemory=$mem} NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF

running() {  # a live (not zombie) process in pid file $1
    [ -s "$1" ] && ps -o stat= -p "$(cat "$1")" 2>/dev/null | grep -qv '^Z'
}
running /run/slurmctld.pid || slurmctld
running /run/slurmd.pid || slurmd
for _ in $(seq 30); do
    if sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
        sinfo; exit 0
    fi
    sleep 1
done
echo "slurm_up: the node did not come up; see /var/log/slurm/" >&2
tail -n 20 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
exit 1
