#!/usr/bin/env bash
# A real two-node Slurm 22.05 cluster on this one machine, for tests.
#
#   cluster.sh install            apt-get install slurm-wlm munge (skipped when present)
#   cluster.sh start              network namespaces + munged + slurmctld + slurmd node1/node2;
#                                 waits until sinfo shows both nodes idle (idempotent)
#   cluster.sh stop               cancels jobs, stops the slurmds and slurmctld, removes the
#                                 namespaces and veths (munged stays, see FACADE_SLURM_STOP_MUNGE)
#   cluster.sh status             sinfo (and squeue)
#   cluster.sh kill-node NODE [--all]
#                                 kill -9 NODE's slurmd (--all: every process on that node,
#                                 i.e. its slurmstepds and running jobs too: a real crash)
#   cluster.sh start-node NODE    start NODE's slurmd again, wait until it is back in service
#   cluster.sh logs               print where the logs are and their tails
#
# Every node is a network namespace (fnode1, fnode2) joined to the host by a veth pair:
#   host 10.203.1.1/24 <-> node1 10.203.1.2/24,   host 10.203.2.1/24 <-> node2 10.203.2.2/24
# slurmctld runs on the host (listening on all addresses, named by 10.203.1.1); each slurmd
# runs in its node's namespace, entered with `nsenter --net` (not `ip netns exec`, which
# remounts /sys and hides the cgroup mounts). Only the network is separate: both nodes share
# the host's filesystem, users and processes, and jobs run as root.
#
# State (slurm.conf, StateSaveLocation, spool dirs, logs, pid files) lives in one directory,
# FACADE_SLURM_DIR (default /tmp/facade-slurm). /etc/slurm/slurm.conf is made a symlink to
# $FACADE_SLURM_DIR/etc/slurm.conf so that plain sbatch/squeue/scancel/sinfo work without
# SLURM_CONF; the daemons are started with SLURM_CONF pointing at the file in that directory.
set -euo pipefail

DIR="${FACADE_SLURM_DIR:-/tmp/facade-slurm}"
CONF_DIR="$DIR/etc"
CONF="$CONF_DIR/slurm.conf"
LOG_DIR="$DIR/log"
RUN_DIR="$DIR/run"
STATE_DIR="$DIR/state"
SPOOL_DIR="$DIR/spool"
NODES=(node1 node2)
NODE_CPUS="${FACADE_SLURM_NODE_CPUS:-1}"
START_TIMEOUT="${FACADE_SLURM_START_TIMEOUT:-60}"
SLURMD_TIMEOUT="${FACADE_SLURM_SLURMD_TIMEOUT:-10}"
ETC_CONF=/etc/slurm/slurm.conf
MARK="# facade-slurm cluster.sh"

export SLURM_CONF="$CONF"

log() { printf 'cluster.sh: %s\n' "$*" >&2; }
die() { log "error: $*"; exit 1; }

need_root() { [ "$(id -u)" = 0 ] || die "must run as root"; }

node_index() {
  case "$1" in
    node1) echo 1 ;;
    node2) echo 2 ;;
    *) die "unknown node '$1' (expected one of: ${NODES[*]})" ;;
  esac
}
node_ns() { echo "fnode$(node_index "$1")"; }
node_addr() { echo "10.203.$(node_index "$1").2"; }
host_addr() { echo "10.203.$(node_index "$1").1"; }
veth_host() { echo "fveth$(node_index "$1")h"; }
veth_ns() { echo "fveth$(node_index "$1")n"; }

# alive and not a zombie (killed daemons are reparented to PID 1, which may reap them late)
pid_alive() {
  [ -n "${1:-}" ] && kill -0 "$1" 2>/dev/null || return 1
  local st; st=$(sed 's/^.*) //' "/proc/$1/stat" 2>/dev/null | cut -d' ' -f1) || return 1
  [ -n "$st" ] && [ "$st" != Z ] && [ "$st" != X ]
}
pid_of_file() { [ -s "$1" ] && tr -dc '0-9' <"$1" || true; }
ctld_pid() {
  local p; p=$(pid_of_file "$RUN_DIR/slurmctld.pid")
  if pid_alive "$p" && grep -q slurmctld "/proc/$p/comm" 2>/dev/null; then echo "$p"; fi
}
slurmd_pid() {
  local p; p=$(pid_of_file "$RUN_DIR/slurmd-$1.pid")
  if pid_alive "$p" && grep -q slurmd "/proc/$p/comm" 2>/dev/null; then echo "$p"; fi
}

# ---------------------------------------------------------------- install
cmd_install() {
  need_root
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null \
    && command -v sbatch >/dev/null && command -v munged >/dev/null; then
    log "slurm and munge already installed ($(slurmctld -V))"
    return 0
  fi
  export DEBIAN_FRONTEND=noninteractive
  if ! apt-get install -y -qq slurm-wlm munge >/dev/null 2>&1; then
    apt-get update -qq
    apt-get install -y -qq slurm-wlm munge >/dev/null
  fi
  log "installed $(slurmctld -V)"
}

# ---------------------------------------------------------------- network
# (no `cmd | grep -q` here: with pipefail, grep -q exiting early makes the pipeline fail)
has() { grep -q -e "$2" <<<"$1"; }
ns_ok() {
  local n=$1 ns vh
  ns=$(node_ns "$n"); vh=$(veth_host "$n")
  [ -e "/run/netns/$ns" ] || return 1
  has "$(ip -o addr show dev "$vh" 2>/dev/null)" "$(host_addr "$n")/24" || return 1
  has "$(ip -o link show dev "$vh" 2>/dev/null)" '[<,]UP[,>]' || return 1
  has "$(ip -n "$ns" -o addr show dev "$(veth_ns "$n")" 2>/dev/null)" "$(node_addr "$n")/24" || return 1
  has "$(ip -n "$ns" route show default 2>/dev/null)" "via $(host_addr "$n")" || return 1
}

ns_down() {
  local n=$1 ns vh
  ns=$(node_ns "$n"); vh=$(veth_host "$n")
  ip link del "$vh" 2>/dev/null || true
  if [ -e "/run/netns/$ns" ]; then ip netns del "$ns" 2>/dev/null || true; fi
}

ns_up() {
  local n=$1 ns vh vn
  ns=$(node_ns "$n"); vh=$(veth_host "$n"); vn=$(veth_ns "$n")
  if ns_ok "$n"; then return 0; fi
  ns_down "$n"
  ip netns add "$ns"
  ip link add "$vh" type veth peer name "$vn" netns "$ns"
  ip addr add "$(host_addr "$n")/24" dev "$vh"
  ip link set "$vh" up
  ip -n "$ns" link set lo up
  ip -n "$ns" addr add "$(node_addr "$n")/24" dev "$vn"
  ip -n "$ns" link set "$vn" up
  ip -n "$ns" route add default via "$(host_addr "$n")"
  ns_ok "$n" || die "could not set up namespace $ns"
}

# ---------------------------------------------------------------- config
write_conf() {
  local host; host=$(hostname -s)
  mkdir -p "$CONF_DIR" "$LOG_DIR" "$RUN_DIR" "$STATE_DIR" "$SPOOL_DIR" "$DIR/jobs"
  cat >"$CONF.tmp" <<EOF
$MARK (FACADE_SLURM_DIR=$DIR); regenerated by every 'cluster.sh start'
ClusterName=facade
SlurmctldHost=$host($(host_addr node1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=$STATE_DIR
SlurmdSpoolDir=$SPOOL_DIR/%n
SlurmctldPidFile=$RUN_DIR/slurmctld.pid
SlurmdPidFile=$RUN_DIR/slurmd-%n.pid
SlurmctldLogFile=$LOG_DIR/slurmctld.log
SlurmdLogFile=$LOG_DIR/slurmd-%n.log
SlurmctldDebug=info
SlurmdDebug=info
# finished jobs stay visible to 'squeue -t all' for an hour
MinJobAge=3600
# a node that was DOWN (not responding) returns to service when its slurmd registers again
ReturnToService=2
# with 10 s a dead slurmd is marked not responding after ~11 s and DOWN after ~18 s, when
# its jobs end as NODE_FAIL
SlurmdTimeout=$SLURMD_TIMEOUT
SlurmctldTimeout=10
MessageTimeout=5
TCPTimeout=2
# scancel: SIGTERM, then SIGKILL after KillWait seconds
KillWait=2
InactiveLimit=0
Waittime=0
# a batch job on a failed node ends as NODE_FAIL instead of being requeued (sbatch --requeue
# asks for requeueing per job)
JobRequeue=0
PropagateResourceLimits=NONE
MailProg=/bin/true
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0,bf_interval=5
NodeName=node1 NodeAddr=$(node_addr node1) CPUs=$NODE_CPUS State=UNKNOWN
NodeName=node2 NodeAddr=$(node_addr node2) CPUs=$NODE_CPUS State=UNKNOWN
PartitionName=main Nodes=node1,node2 Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
  mv "$CONF.tmp" "$CONF"
  # cgroup.conf is read from the directory of slurm.conf; with proctrack/linuxproc and
  # task/none nothing uses cgroups, this only keeps the plugins from probing them.
  cat >"$CONF_DIR/cgroup.conf" <<EOF
$MARK
CgroupPlugin=autodetect
IgnoreSystemd=yes
EOF
  link_etc_conf
}

# /etc/slurm/slurm.conf -> $CONF, so clients need no SLURM_CONF.
link_etc_conf() {
  mkdir -p /etc/slurm
  if [ -L "$ETC_CONF" ]; then
    [ "$(readlink "$ETC_CONF")" = "$CONF" ] && return 0
    rm -f "$ETC_CONF"
  elif [ -e "$ETC_CONF" ]; then
    if ! grep -q "^$MARK" "$ETC_CONF"; then
      mv "$ETC_CONF" "$ETC_CONF.facade-backup.$(date +%s)"
      log "moved the existing $ETC_CONF aside"
    else
      rm -f "$ETC_CONF"
    fi
  fi
  ln -s "$CONF" "$ETC_CONF"
}

# ---------------------------------------------------------------- munge
munge_ok() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }

start_munge() {
  if munge_ok; then return 0; fi
  mkdir -p /etc/munge /run/munge /var/lib/munge /var/log/munge
  chown munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge
  chmod 0700 /etc/munge /var/lib/munge /var/log/munge
  chmod 0755 /run/munge
  if [ ! -s /etc/munge/munge.key ]; then
    if command -v mungekey >/dev/null; then
      runuser -u munge -- mungekey --create --keyfile=/etc/munge/munge.key
    else
      dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
    fi
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
  fi
  # a munged that does not answer (e.g. its socket was removed) is stopped first: a second
  # munged would take over the socket path and the first one unlinks it when it exits
  local old; old=$(pid_of_file /run/munge/munged.pid)
  if pid_alive "$old" && grep -q munged "/proc/$old/comm" 2>/dev/null; then
    log "munged (pid $old) does not answer: restarting it"
    stop_pid "$old"
  fi
  # a stale socket or pid file from a killed munged makes the new one refuse to start
  rm -f /run/munge/munged.pid /run/munge/munge.socket.2 /run/munge/munge.socket.2.lock
  runuser -u munge -- /usr/sbin/munged --force
  touch "$RUN_DIR/munged.started-by-cluster.sh"
  local i
  for i in $(seq 50); do munge_ok && return 0; sleep 0.1; done
  die "munged did not come up (see /var/log/munge/munged.log)"
}

# ---------------------------------------------------------------- daemons
start_ctld() {
  local fresh=$1
  if [ -n "$(ctld_pid)" ]; then return 0; fi
  if [ "$fresh" = 1 ]; then
    # -c: a clean start, no jobs or node states from an earlier run
    slurmctld -c
  else
    slurmctld
  fi
  local i
  for i in $(seq 100); do
    if [ -n "$(ctld_pid)" ] && has "$(scontrol ping 2>/dev/null)" 'is UP'; then return 0; fi
    sleep 0.1
  done
  fail "slurmctld did not come up"
}

start_slurmd() {
  local n=$1
  if [ -n "$(slurmd_pid "$n")" ]; then return 0; fi
  ns_up "$n"
  mkdir -p "$SPOOL_DIR/$n"
  nsenter --net="/run/netns/$(node_ns "$n")" -- slurmd -N "$n"
  local i
  for i in $(seq 100); do
    [ -n "$(slurmd_pid "$n")" ] && return 0
    sleep 0.1
  done
  fail "slurmd for $n did not start"
}

# node state as sinfo prints it (idle, alloc, mix, down*, unk*, drain, ...)
node_state() { { sinfo -h -N -n "$1" -o '%t' 2>/dev/null || true; } | sed -n 1p; }

wait_nodes() {
  local want=$1; shift
  local deadline=$((SECONDS + START_TIMEOUT)) n st ok
  while :; do
    ok=1
    for n in "$@"; do
      st=$(node_state "$n")
      case "$want:$st" in
        idle:idle) ;;
        up:idle | up:alloc | up:mix | up:comp) ;;
        *) ok=0 ;;
      esac
    done
    [ "$ok" = 1 ] && return 0
    if [ "$SECONDS" -ge "$deadline" ]; then
      fail "nodes $* not $want after ${START_TIMEOUT}s"
    fi
    sleep 0.25
  done
}

print_logs() {
  local f
  for f in "$LOG_DIR"/*.log /var/log/munge/munged.log; do
    [ -f "$f" ] || continue
    echo "----- tail -n 40 $f" >&2
    tail -n 40 "$f" >&2 || true
  done
}

fail() {
  log "error: $*"
  sinfo -N -l >&2 2>&1 || true
  print_logs
  log "logs: $LOG_DIR"
  exit 1
}

running() {
  [ -n "$(ctld_pid)" ] || return 1
  local n
  for n in "${NODES[@]}"; do
    [ -n "$(slurmd_pid "$n")" ] || return 1
    ns_ok "$n" || return 1
  done
  [ -L "$ETC_CONF" ] && [ "$(readlink "$ETC_CONF")" = "$CONF" ] || return 1
  munge_ok || return 1
  has "$(scontrol ping 2>/dev/null)" 'is UP' || return 1
}

cmd_start() {
  need_root
  command -v slurmctld >/dev/null || die "slurm is not installed: run '$0 install'"
  if running; then
    wait_nodes up "${NODES[@]}"
    log "already running: $(sinfo -h -N -o '%N=%t' | tr '\n' ' ')"
    log "config: $CONF (linked from $ETC_CONF); logs: $LOG_DIR"
    return 0
  fi
  local fresh=0
  if [ -z "$(ctld_pid)" ]; then
    fresh=1
    # nothing of an earlier run survives: no slurmd, no state, no spool, no logs
    local n
    for n in "${NODES[@]}"; do
      stop_slurmd "$n"
      kill_ns_procs "$(node_ns "$n")" KILL
    done
    rm -rf "$STATE_DIR" "$SPOOL_DIR" "$LOG_DIR"
    write_conf
  else
    link_etc_conf
  fi
  local n
  for n in "${NODES[@]}"; do
    # a slurmd whose namespace went away (or was rebuilt) has lost its network: restart it
    if ! ns_ok "$n"; then stop_slurmd "$n"; fi
    ns_up "$n"
  done
  start_munge
  start_ctld "$fresh"
  for n in "${NODES[@]}"; do start_slurmd "$n"; done
  if [ "$fresh" = 1 ]; then
    wait_nodes idle "${NODES[@]}"
    # the main scheduler first runs ~3 s after slurmctld starts (then once a second); wait
    # for that pass so that the first job submitted starts as promptly as later ones
    local i
    for i in $(seq 50); do
      grep -q 'SchedulerParameters=' "$LOG_DIR/slurmctld.log" 2>/dev/null && break
      sleep 0.1
    done
  else
    wait_nodes up "${NODES[@]}"
  fi
  log "running: $(sinfo -h -N -o '%N=%t' | tr '\n' ' ')"
  log "config: $CONF (linked from $ETC_CONF); logs: $LOG_DIR"
}

# TERM a pid, wait up to $2 tenths of a second, then KILL
stop_pid() {
  local p=$1 tries=${2:-50} i
  pid_alive "$p" || return 0
  kill -TERM "$p" 2>/dev/null || true
  for i in $(seq "$tries"); do pid_alive "$p" || return 0; sleep 0.1; done
  kill -KILL "$p" 2>/dev/null || true
  for i in $(seq 20); do pid_alive "$p" || return 0; sleep 0.1; done
}

stop_slurmd() {
  local n=$1 p
  p=$(slurmd_pid "$n")
  [ -n "$p" ] && stop_pid "$p"
  rm -f "$RUN_DIR/slurmd-$n.pid"
}

# every process left in a node's namespace (slurmstepd, jobs): started by this cluster
kill_ns_procs() {
  local ns=$1 sig=$2 p
  [ -e "/run/netns/$ns" ] || return 0
  for p in $(ip netns pids "$ns" 2>/dev/null); do kill "-$sig" "$p" 2>/dev/null || true; done
}

cmd_stop() {
  need_root
  local n p i
  # TERM slurmctld and both slurmds at once (each takes 1-3 s to exit), then wait
  local pids=() q
  p=$(ctld_pid); [ -n "$p" ] && pids+=("$p")
  for n in "${NODES[@]}"; do p=$(slurmd_pid "$n"); [ -n "$p" ] && pids+=("$p"); done
  for q in "${pids[@]}"; do kill -TERM "$q" 2>/dev/null || true; done
  for q in "${pids[@]}"; do stop_pid "$q" 100; done
  rm -f "$RUN_DIR/slurmctld.pid" "$RUN_DIR"/slurmd-*.pid
  for n in "${NODES[@]}"; do
    kill_ns_procs "$(node_ns "$n")" TERM
  done
  for i in $(seq 20); do
    local left=0
    for n in "${NODES[@]}"; do
      [ -e "/run/netns/$(node_ns "$n")" ] && [ -n "$(ip netns pids "$(node_ns "$n")" 2>/dev/null)" ] && left=1
    done
    [ "$left" = 0 ] && break
    sleep 0.1
  done
  for n in "${NODES[@]}"; do
    kill_ns_procs "$(node_ns "$n")" KILL
    ns_down "$n"
  done
  if [ "${FACADE_SLURM_STOP_MUNGE:-0}" = 1 ] && [ -e "$RUN_DIR/munged.started-by-cluster.sh" ]; then
    p=$(pid_of_file /run/munge/munged.pid)
    [ -n "$p" ] && stop_pid "$p"
    rm -f "$RUN_DIR/munged.started-by-cluster.sh"
  fi
  log "stopped (state and logs kept in $DIR until the next start)"
}

cmd_status() {
  if [ -z "$(ctld_pid)" ]; then
    log "slurmctld is not running"
    return 1
  fi
  sinfo
  echo
  sinfo -N -o '%N %T %C %E'
  echo
  squeue -t all -o '%.8i %.10T %.12N %.20j %r' 2>/dev/null | sed -n 1,40p
  log "logs: $LOG_DIR"
}

cmd_kill_node() {
  need_root
  local n=${1:?usage: kill-node NODE [--all]} mode=${2:-} p
  node_index "$n" >/dev/null
  p=$(slurmd_pid "$n")
  if [ -n "$p" ]; then
    kill -KILL "$p"
    rm -f "$RUN_DIR/slurmd-$n.pid"
    log "killed slurmd of $n (pid $p)"
  else
    log "slurmd of $n was not running"
  fi
  if [ "$mode" = --all ]; then
    kill_ns_procs "$(node_ns "$n")" KILL
    log "killed every process on $n"
  fi
}

cmd_start_node() {
  need_root
  local n=${1:?usage: start-node NODE}
  node_index "$n" >/dev/null
  [ -n "$(ctld_pid)" ] || die "slurmctld is not running: use '$0 start'"
  start_slurmd "$n"
  wait_nodes up "$n"
  log "$n is back: $(node_state "$n")"
}

cmd_logs() {
  print_logs
  log "logs: $LOG_DIR"
}

case "${1:-}" in
  install) cmd_install ;;
  start) cmd_start ;;
  stop) cmd_stop ;;
  status) cmd_status ;;
  kill-node) shift; cmd_kill_node "$@" ;;
  start-node) shift; cmd_start_node "$@" ;;
  logs) cmd_logs ;;
  *)
    sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//' >&2
    exit 2
    ;;
esac
