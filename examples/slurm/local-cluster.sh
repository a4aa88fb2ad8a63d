#!/usr/bin/env bash
# A one-node Slurm cluster on loopback, in a folder of its own, for trying
# the array sweep (sweep.sbatch) on one machine:
#
#   examples/slurm/local-cluster.sh up DIR     # start munged, slurmctld, slurmd; print the SLURM_CONF to export
#   examples/slurm/local-cluster.sh down DIR   # stop them (by the process ids recorded in DIR)
#
# Needs Debian's slurm-wlm and munge (apt-get install slurm-wlm munge) and
# root (slurmd starts jobs as their user). Everything lives in DIR: the
# munge key and socket, slurm.conf, state, spool, logs; the ports are picked
# from the process id so that two clusters on one machine do not meet.
# Exit code 77: this machine cannot run the cluster (no Slurm, not root,
# or the daemons did not come up); the message says why.
set -euo pipefail

skip() { echo "local-cluster: $*" >&2; exit 77; }

up() {
    local dir=$1
    command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null \
        || skip "slurmctld, slurmd or munged not found (apt-get install slurm-wlm munge)"
    [ "$(id -u)" = 0 ] || skip "needs root"
    id munge >/dev/null 2>&1 || skip "no munge user"
    mkdir -p "$dir"
    dir=$(cd "$dir" && pwd)
    mkdir -p "$dir/munge" "$dir/munge-key" "$dir/state" "$dir/spool" "$dir/log"
    chmod 755 "$dir"
    # munged checks that its key is private and that its socket's folder is
    # its own and open to all for lookup.
    dd if=/dev/urandom of="$dir/munge-key/munge.key" bs=1 count=128 status=none
    chown -R munge:munge "$dir/munge" "$dir/munge-key"
    chmod 755 "$dir/munge"
    chmod 700 "$dir/munge-key"
    chmod 400 "$dir/munge-key/munge.key"
    local socket="$dir/munge/munge.socket"
    runuser -u munge -- munged --socket="$socket" --key-file="$dir/munge-key/munge.key" \
        --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge-key/munged.log" \
        --seed-file="$dir/munge-key/munged.seed" || skip "munged did not start (see $dir/munge-key/munged.log)"
    local base=$((20000 + ($$ % 20000)))
    cat >"$dir/slurm.conf" <<CONF
ClusterName=fovservo
SlurmctldHost=localhost
SlurmctldPort=$base
SlurmdPort=$((base + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MailProg=/bin/true
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF="$dir/slurm.conf"
    slurmctld -D -f "$SLURM_CONF" >"$dir/log/slurmctld.out" 2>&1 &
    echo $! >"$dir/slurmctld.daemon"
    slurmd -D -N localhost -f "$SLURM_CONF" >"$dir/log/slurmd.out" 2>&1 &
    echo $! >"$dir/slurmd.daemon"
    for _ in $(seq 1 100); do
        if [ "$(sinfo -h -o %T 2>/dev/null | head -1)" = idle ]; then
            echo "export SLURM_CONF=$SLURM_CONF"
            return 0
        fi
        sleep 0.2
    done
    down "$dir"
    skip "the node did not become idle within 20 s (logs in $dir/log)"
}

# Stops one daemon by its recorded process id and waits (10 s at most)
# until it has gone, so that its folder can be removed.
stop() {
    local pidfile=$1
    [ -f "$pidfile" ] || return 0
    local pid
    pid=$(cat "$pidfile")
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 1 50); do
        kill -0 "$pid" 2>/dev/null || break
        sleep 0.2
    done
    rm -f "$pidfile"
}

down() {
    local dir=$1
    stop "$dir/slurmd.daemon"
    stop "$dir/slurmctld.daemon"
    stop "$dir/munge/munged.pid"
}

case "${1:-}" in
    up) up "${2:?usage: $0 up DIR}" ;;
    down) down "${2:?usage: $0 down DIR}" ;;
    *) echo "usage: $0 up|down DIR" >&2; exit 2 ;;
esac
