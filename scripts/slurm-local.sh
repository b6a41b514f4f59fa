#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, to try campaign job scripts and run the
# `slurm` test (tests/test_slurm.sh) without a real cluster.
#
#   scripts/slurm-local.sh start    installs Debian's slurm-wlm and munge when missing
#                                   (apt-get, root), writes the configuration, starts
#                                   munged, slurmctld and slurmd, waits for the node to
#                                   be idle; running daemons are left as they are
#   scripts/slurm-local.sh stop     stops the three daemons (by their pid files)
#   scripts/slurm-local.sh status   the daemons' pids, sinfo and squeue
#   scripts/slurm-local.sh env      prints `export SLURM_CONF=...`; then sbatch, squeue,
#                                   scontrol and sinfo talk to this cluster:
#                                   eval "$(scripts/slurm-local.sh env)"
#
# Everything lives under $QS_SLURM_ROOT (default /var/tmp/qs-slurm): slurm.conf, a
# private munge key and socket, the controller's state, the node's spool, pid files
# and logs (log/slurmctld.log, log/slurmd.log). Nothing is written to /etc; a munged
# or Slurm already installed on the machine is not used. Ports: $QS_SLURM_PORT
# (slurmctld, default 6817) and that + 1 (slurmd).
#
# The cluster: one node, `hostname -s` at 127.0.0.1, with the CPUs, sockets, cores and
# memory `slurmd -C` finds; one partition `local` (the default, no time limit of its
# own); select/cons_tres over CPUs, proctrack/linuxproc and task/none (no cgroups or
# systemd needed, so it runs in a container); no accounting database (follow jobs with
# `scontrol show job ID`, kept 10 minutes after they end: MinJobAge=600).
# Time limits: Slurm's unit is the minute (`--time=1` is 1 min, OverTimeLimit=0) and
# the controller looks for jobs over their limit about every 30 s, so a 1-minute job
# ends 60-90 s after it starts. At the limit every process of the job gets SIGTERM,
# and SIGKILL KillWait = 30 s later (QS_SLURM_KILLWAIT).
# The daemons run under `nice -n 19` (QS_SLURM_NICE); a job runs at the nice value of
# the sbatch that submitted it (PropagatePrioProcess=1): `nice -n 19 sbatch ...`.
set -euo pipefail

root=${QS_SLURM_ROOT:-/var/tmp/qs-slurm}
port=${QS_SLURM_PORT:-6817}
killwait=${QS_SLURM_KILLWAIT:-30}
nicelevel=${QS_SLURM_NICE:-19}
node=$(hostname -s)
conf="$root/slurm.conf"
socket="$root/munge/munge.socket.2"
export SLURM_CONF="$conf"

say() { echo "slurm-local: $*"; }
die() { echo "slurm-local: $*" >&2; exit 1; }

# A daemon is running if its pid file names a live process of that program.
alive() {  # alive PIDFILE PROGRAM
  local pid
  [ -s "$1" ] || return 1
  pid=$(cat "$1")
  [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null && grep -q "$2" "/proc/$pid/comm" 2>/dev/null
}

install_packages() {
  local p missing=()
  for p in slurm-wlm slurmctld slurmd slurm-client munge; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  command -v apt-get >/dev/null || die "no apt-get to install ${missing[*]}"
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  # Packages' own init scripts must not start daemons with the system's configuration.
  local policy=/usr/sbin/policy-rc.d made_policy=0
  if [ ! -e "$policy" ]; then
    printf '#!/bin/sh\nexit 101\n' | $sudo tee "$policy" >/dev/null && $sudo chmod 755 "$policy" && made_policy=1
  fi
  say "installing ${missing[*]}"
  local rc=0
  {
    export DEBIAN_FRONTEND=noninteractive
    $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null ||
      { $sudo apt-get update -qq && $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null; }
  } || rc=$?
  [ $made_policy = 1 ] && $sudo rm -f "$policy"
  [ $rc -eq 0 ] || die "apt-get install ${missing[*]} failed"
}

write_config() {
  mkdir -p "$root"/{state,spool,log,run,munge}
  chmod 700 "$root/munge"
  # The node as slurmd sees it (CPUs, boards, sockets, cores, threads, memory).
  local hw mem
  hw=$(slurmd -C | head -1 | tr ' ' '\n' | grep -E '^(CPUs|Boards|SocketsPerBoard|CoresPerSocket|ThreadsPerCore)=' | tr '\n' ' ')
  mem=$(slurmd -C | head -1 | tr ' ' '\n' | sed -n 's/^RealMemory=//p')
  [ -n "$hw" ] && [ -n "$mem" ] || die "slurmd -C did not describe this node"
  mem=$((mem * 9 / 10))  # a little under what it has, or the node is drained
  local new="$root/slurm.conf.new"
  cat > "$new" <<CONF
# Written by scripts/slurm-local.sh: a one-node cluster on this machine.
ClusterName=qslocal
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$root/state
SlurmdSpoolDir=$root/spool
SlurmctldPidFile=$root/run/slurmctld.pid
SlurmdPidFile=$root/run/slurmd.pid
SlurmctldLogFile=$root/log/slurmctld.log
SlurmdLogFile=$root/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
# Jobs run at the nice value of the sbatch (or srun) that submitted them.
PropagatePrioProcess=1
ReturnToService=2
# Time limits: SIGTERM at the limit, SIGKILL KillWait seconds later, no grace minutes.
KillWait=$killwait
OverTimeLimit=0
MinJobAge=600
InactiveLimit=0
SlurmctldTimeout=60
SlurmdTimeout=300
NodeName=$node NodeAddr=127.0.0.1 ${hw}RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
  if [ -f "$conf" ] && cmp -s "$new" "$conf"; then rm -f "$new"; config_changed=0; return; fi
  mv "$new" "$conf"
  config_changed=1
}

start_munge() {
  if alive "$root/run/munged.pid" munged && munge -n -S "$socket" 2>/dev/null | unmunge -S "$socket" >/dev/null 2>&1; then
    return 0
  fi
  if [ ! -s "$root/munge/munge.key" ]; then
    dd if=/dev/urandom of="$root/munge/munge.key" bs=1024 count=1 status=none
    chmod 400 "$root/munge/munge.key"
  fi
  rm -f "$socket" "$socket.lock"
  # --force: /var/tmp is world-writable (sticky); the key and socket dir are ours (0700).
  nice -n "$nicelevel" munged --force --key-file="$root/munge/munge.key" --socket="$socket" \
    --pid-file="$root/run/munged.pid" --log-file="$root/log/munged.log" --seed-file="$root/munge/munged.seed"
  local _
  for _ in $(seq 1 50); do
    munge -n -S "$socket" 2>/dev/null | unmunge -S "$socket" >/dev/null 2>&1 && return 0
    sleep 0.2
  done
  die "munged did not start (see $root/log/munged.log)"
}

stop_daemon() {  # stop_daemon PIDFILE PROGRAM: SIGTERM, then wait for that pid to exit
  alive "$1" "$2" || { rm -f "$1"; return 0; }
  local pid _
  pid=$(cat "$1")
  kill -TERM "$pid"
  # The daemons remove their pid files as they begin to exit: wait for the process.
  for _ in $(seq 1 100); do
    kill -0 "$pid" 2>/dev/null && grep -q "$2" "/proc/$pid/comm" 2>/dev/null || { rm -f "$1"; return 0; }
    sleep 0.2
  done
  say "$2 (pid $pid) still running after 20 s; SIGKILL"
  kill -KILL "$pid" 2>/dev/null || true
  rm -f "$1"
}

cmd_start() {
  install_packages
  write_config
  if [ "$config_changed" = 1 ] && { alive "$root/run/slurmctld.pid" slurmctld || alive "$root/run/slurmd.pid" slurmd; }; then
    say "configuration changed: restarting the daemons"
    stop_daemon "$root/run/slurmd.pid" slurmd
    stop_daemon "$root/run/slurmctld.pid" slurmctld
  fi
  start_munge
  if ! alive "$root/run/slurmctld.pid" slurmctld; then
    nice -n "$nicelevel" slurmctld -f "$conf" || die "slurmctld did not start (see $root/log/slurmctld.log)"
  fi
  if ! alive "$root/run/slurmd.pid" slurmd; then
    nice -n "$nicelevel" slurmd -f "$conf" || die "slurmd did not start (see $root/log/slurmd.log)"
  fi
  # The node registers; one left down or drained by an earlier run is resumed.
  local _ state=""
  for _ in $(seq 1 60); do
    state=$(sinfo -h -n "$node" -o '%T' 2>/dev/null | head -1 || true)
    case "$state" in
      idle* | mixed* | allocated* | completing*) break ;;
      down* | drain* | drained*) scontrol update nodename="$node" state=resume 2>/dev/null || true ;;
    esac
    sleep 1
  done
  case "$state" in
    idle* | mixed* | allocated* | completing*) ;;
    *) die "node $node is '${state:-unknown}' after 60 s (logs in $root/log)" ;;
  esac
  say "up: node $node ($state), partition local, $(sinfo -h -o '%c' | head -1) CPUs; $(slurmctld -V)"
  say "export SLURM_CONF=$conf   (or: eval \"\$($0 env)\")"
}

cmd_stop() {
  stop_daemon "$root/run/slurmd.pid" slurmd
  stop_daemon "$root/run/slurmctld.pid" slurmctld
  stop_daemon "$root/run/munged.pid" munged
  say "stopped"
}

cmd_status() {
  local d f running=0
  for d in munged slurmctld slurmd; do
    f="$root/run/$d.pid"
    if alive "$f" "$d"; then say "$d running (pid $(cat "$f"))"; running=$((running + 1))
    else say "$d not running"; fi
  done
  if [ $running -eq 3 ]; then
    sinfo
    squeue
  fi
  [ $running -eq 3 ]
}

case "${1:-}" in
  start) cmd_start ;;
  stop) cmd_stop ;;
  status) cmd_status ;;
  env) echo "export SLURM_CONF=$conf" ;;
  *) echo "usage: $0 start|stop|status|env   (root: $root)" >&2; exit 2 ;;
esac
