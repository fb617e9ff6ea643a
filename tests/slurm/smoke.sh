#!/usr/bin/env bash
# Checks that the cluster of cluster.sh really works: jobs on both nodes, dependencies,
# squeue -t all, scancel, reaching the host from a job, node loss and return, and prints
# sbatch and submit-to-completion timings. Starts the cluster (idempotent) and leaves it
# running; `smoke.sh --stop` stops it at the end. Ends with "N passed, N failed".
set -uo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
CLUSTER="$HERE/cluster.sh"
DIR="${FACADE_SLURM_DIR:-/tmp/facade-slurm}"
"$CLUSTER" start || exit 1
WORK="$DIR/jobs/smoke.$$"
mkdir -p "$WORK"
cd "$WORK" || exit 1

passed=0 failed=0
ok() { passed=$((passed + 1)); echo "ok   $*"; }
bad() { failed=$((failed + 1)); echo "FAIL $*"; }
check() { local what=$1; shift; if "$@"; then ok "$what"; else bad "$what"; fi; }

submit() { sbatch --parsable -o "$WORK/out-%j.txt" "$@"; }
state() { squeue -h -t all -j "$1" -o '%T' 2>/dev/null; }
# wait until job $1 is in one of the states $2 (|-separated), at most $3 s
wait_state() {
  local j=$1 want=$2 limit=${3:-30} t0=$SECONDS s
  while [ $((SECONDS - t0)) -lt "$limit" ]; do
    s=$(state "$j")
    if [[ "|$want|" == *"|$s|"* ]]; then return 0; fi
    sleep 0.2
  done
  echo "     job $j is '$(state "$j")', wanted $want" >&2
  return 1
}
node_state() { sinfo -h -N -n "$1" -o '%t' 2>/dev/null; }
wait_node() {
  local n=$1 want=$2 limit=${3:-40} t0=$SECONDS
  while [ $((SECONDS - t0)) -lt "$limit" ]; do
    [[ "|$want|" == *"|$(node_state "$n")|"* ]] && return 0
    sleep 0.2
  done
  echo "     $n is '$(node_state "$n")', wanted $want" >&2
  return 1
}

# 1. four jobs, on both nodes
ids=()
for _ in 1 2 3 4; do ids+=("$(submit --wrap 'hostname; echo $SLURMD_NODENAME; sleep 1')"); done
all_done() { local j; for j in "${ids[@]}"; do wait_state "$j" COMPLETED 30 || return 1; done; }
check "4 jobs complete" all_done
nodes=$(for j in "${ids[@]}"; do sed -n 2p "out-$j.txt"; done | sort -u | tr '\n' ' ')
check "jobs ran on node1 and node2 (saw: $nodes)" test "$nodes" = "node1 node2 "
check "squeue -t all lists finished jobs (MinJobAge)" \
  test "$(squeue -h -t all -j "${ids[0]}" -o '%i %T' 2>/dev/null)" = "${ids[0]} COMPLETED"

# 2. dependencies
a=$(submit --wrap 'sleep 1')
b=$(submit --dependency=afterok:"$a" --kill-on-invalid-dep=yes --wrap 'true')
f=$(submit --wrap 'exit 3')
g=$(submit --dependency=afterok:"$f" --kill-on-invalid-dep=yes --wrap 'true')
check "afterok child runs after its parent" wait_state "$b" COMPLETED 30
check "failed parent is FAILED" wait_state "$f" FAILED 30
check "afterok child of a failed parent is CANCELLED (--kill-on-invalid-dep)" wait_state "$g" CANCELLED 30
check "its reason is DependencyNeverSatisfied" \
  test "$(squeue -h -t all -j "$g" -o '%r')" = DependencyNeverSatisfied
check "exit code 3:0 in scontrol" \
  bash -c "scontrol -o show job $f | grep -q 'ExitCode=3:0'"

# 3. scancel
c=$(submit --wrap 'sleep 60')
check "sleep job RUNNING" wait_state "$c" RUNNING 30
scancel "$c"
check "scancel'd job CANCELLED" wait_state "$c" CANCELLED 15

# 4. a job reaches a server on the host through the node's gateway address (a job's
# 127.0.0.1 is its node's own loopback)
port=$((20000 + $$ % 20000))
python3 -m http.server --bind 0.0.0.0 "$port" --directory "$WORK" >/dev/null 2>&1 &
srv=$!
sleep 0.5
echo hello >"$WORK/hello.txt"
h=$(submit -w node2 --wrap "python3 -c 'import urllib.request as u; print(u.urlopen(\"http://10.203.2.1:$port/hello.txt\", timeout=5).read().decode().strip())'")
wait_state "$h" 'COMPLETED|FAILED' 30
check "job on node2 fetched from the host at 10.203.2.1" grep -qx hello "out-$h.txt"
kill "$srv" 2>/dev/null; wait "$srv" 2>/dev/null

# 5. node loss: kill node1's slurmd under a running job, then bring it back
k=$(submit -w node1 --wrap 'sleep 60')
check "job on node1 RUNNING" wait_state "$k" RUNNING 30
t0=$(date +%s%N)
"$CLUSTER" kill-node node1 --all
check "job on the lost node ends NODE_FAIL" wait_state "$k" NODE_FAIL 60
echo "     node loss noticed after $((($(date +%s%N) - t0) / 1000000)) ms"
check "node1 is down" wait_node node1 'down*|down' 5
"$CLUSTER" start-node node1
check "node1 back to idle" wait_node node1 idle 30
r=$(submit -w node1 --wrap 'echo $SLURMD_NODENAME')
check "node1 runs jobs again" wait_state "$r" COMPLETED 30

# 6. timings
ms() { echo $((($(date +%s%N) - $1) / 1000000)); }
median() { sort -n | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : int((a[NR/2] + a[NR/2+1]) / 2)}'; }
subs=() lats=() last=
for _ in $(seq 20); do
  t=$(date +%s%N); last=$(sbatch --parsable -o /dev/null --wrap true); subs+=("$(ms "$t")")
done
wait_state "$last" COMPLETED 60 >/dev/null
for _ in $(seq 10); do
  t=$(date +%s%N); j=$(sbatch --parsable -o /dev/null --wrap true)
  while [ "$(state "$j")" != COMPLETED ]; do sleep 0.02; done
  lats+=("$(ms "$t")")
done
echo "timing: sbatch --parsable median $(printf '%s\n' "${subs[@]}" | median) ms (20 runs)"
echo "timing: submit to COMPLETED median $(printf '%s\n' "${lats[@]}" | median) ms (10 runs, squeue polled every 20 ms)"

[ "${1:-}" = --stop ] && "$CLUSTER" stop
echo "smoke: $passed passed, $failed failed"
[ "$failed" = 0 ]
