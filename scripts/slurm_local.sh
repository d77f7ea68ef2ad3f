#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, for tests:
#   bash scripts/slurm_local.sh start   # install (Debian slurm-wlm, munge) if missing, start munged, slurmctld, slurmd; wait until the node is idle
#   bash scripts/slurm_local.sh stop    # stop what start started
# Needs root (it writes /etc/munge and /etc/slurm). State lives under
# $SLURM_LOCAL_DIR (default /tmp/spoutlab-slurm).
set -euo pipefail
state=${SLURM_LOCAL_DIR:-/tmp/spoutlab-slurm}
host=$(hostname)
stop() {
    for f in "$state/slurmd.pid" "$state/slurmctld.pid" "$state/munged.pid"; do
        [[ -f $f ]] && kill "$(cat "$f")" 2>/dev/null || true
    done
    sleep 1
    for f in "$state/slurmd.pid" "$state/slurmctld.pid" "$state/munged.pid"; do
        [[ -f $f ]] && kill -9 "$(cat "$f")" 2>/dev/null || true
        rm -f "$f"
    done
}
start() {
    if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
        echo "slurm_local.sh: installing slurm-wlm and munge"
        apt-get update -qq </dev/null >/dev/null 2>&1 || true
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge </dev/null >/dev/null 2>&1
    fi
    mkdir -p "$state"/{spool,ctld,log}
    # munge: a fresh key, its directories owned by munge.
    mkdir -p /etc/munge /var/run/munge /var/log/munge /var/lib/munge
    [[ -s /etc/munge/munge.key ]] || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    chown -R munge:munge /etc/munge /var/run/munge /var/log/munge /var/lib/munge
    chmod 700 /etc/munge; chmod 400 /etc/munge/munge.key
    # Daemons get no terminal or pipes of the caller (they outlive this script).
    if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
        echo "slurm_local.sh: using the munged already running"
    else
    runuser -u munge -- munged --force --pid-file="$state/munged.pid" </dev/null >/dev/null 2>&1 || munged --force </dev/null >/dev/null 2>&1
    [[ -f $state/munged.pid ]] || pgrep -n munged > "$state/munged.pid"
    fi
    munge -n | unmunge | grep -q "STATUS: *Success" || { echo "slurm_local.sh: munge does not work" >&2; exit 1; }
    mkdir -p /etc/slurm
    cat > /etc/slurm/slurm.conf <<CONF
ClusterName=spoutlab
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
MinJobAge=30
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    if sinfo -h >/dev/null 2>&1; then
        echo "slurm_local.sh: a Slurm controller already answers; not starting another" >&2
        exit 1
    fi
    slurmctld </dev/null >/dev/null 2>&1
    slurmd </dev/null >/dev/null 2>&1
    for _ in $(seq 60); do
        if sinfo -h -o %T 2>/dev/null | grep -q idle; then echo "slurm_local.sh: node $host idle"; return 0; fi
        sleep 1
    done
    echo "slurm_local.sh: the node did not come up" >&2
    tail -5 "$state/log/slurmctld.log" "$state/log/slurmd.log" >&2 || true
    stop
    exit 1
}
case "${1:-}" in
    start) start ;;
    stop) stop ;;
    *) echo "usage: $0 start|stop" >&2; exit 2 ;;
esac
