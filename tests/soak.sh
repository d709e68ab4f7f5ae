#!/usr/bin/env bash
# The soak of the daemon set (RELIABILITY.md): `tellegen up --sim` for DURATION seconds (default
# 3600) with a task every few seconds (the gripper from A to B and back, 1.5 s each, `move
# --wait`), recording each process's RSS at the start (after the first task) and at the end, the
# tasks sent and completed, and the bridge's safe-state entries and report at shutdown.
#
#   tests/soak.sh [DURATION_S] [OUT_DIR]      (a release build: cargo build --release -p tellegen;
#                                             TELLEGEN=path runs another binary)
set -euo pipefail
cd "$(dirname "$0")/.."
duration=${1:-3600}
out=${2:-target/soak}
exe=${TELLEGEN:-target/release/tellegen}
mkdir -p "$out"
log="$out/up.log"
rss="$out/rss.tsv"

"$exe" up --sim >"$log" 2>&1 &
up=$!
trap 'kill -TERM $up 2>/dev/null || true' EXIT
# the endpoint the launcher prints, and every process live
for _ in $(seq 300); do
  grep -q "all 3 processes live" "$log" 2>/dev/null && break
  sleep 0.1
done
endpoint=$(sed -n 's/.*joining the set: --connect \([^ ]*\).*/\1/p' "$log" | head -1)
[ -n "$endpoint" ] || { echo "soak: the set did not start"; cat "$log"; exit 1; }
# the set's own task first (the case study), then ours
for _ in $(seq 100); do grep -q "\[up\] task 1: " "$log" && break; sleep 0.1; done

pids() { # role pid, for the launcher's children
  for p in $(pgrep -P "$up"); do
    echo "$(tr '\0' ' ' </proc/"$p"/cmdline | awk '{print $2}') $p"
  done
}
sample() { # label: VmRSS [kB] of every process of the set
  { printf '%s\tlauncher\t%s\n' "$1" "$(awk '/VmRSS/{print $2}' /proc/$up/status)"
    pids | while read -r role pid; do
      printf '%s\t%s\t%s\n' "$1" "$role" "$(awk '/VmRSS/{print $2}' /proc/"$pid"/status)"
    done; } >>"$rss"
}

: >"$rss"
sent=0 completed=0 failed=0
start=$(date +%s)
next_sample=$start
targets=("269,155" "233,-172")
while [ $(( $(date +%s) - start )) -lt "$duration" ]; do
  to=${targets[$((sent % 2))]}
  sent=$((sent + 1))
  if "$exe" move --connect "$endpoint" --to "$to" --in 1.5s --wait >>"$out/moves.log" 2>&1; then
    completed=$((completed + 1))
  else
    failed=$((failed + 1))
    echo "soak: task $sent to $to failed at $(( $(date +%s) - start )) s" >>"$out/moves.log"
  fi
  now=$(date +%s)
  if [ "$now" -ge "$next_sample" ]; then
    sample $((now - start))
    next_sample=$((now + 300))
  fi
  sleep 1
done
sample end
kill -TERM $up
wait $up || true
trap - EXIT

{
  echo "duration ${duration} s, tasks sent ${sent}, completed ${completed}, failed ${failed}"
  echo "safe-state entries logged: $(grep -c 'actuators to the safe state' "$log" || true)"
  grep -E '\[(bridge|torque)\] (bridge|torque): [0-9]+ cycles' "$log" || true
  echo "RSS [kB] (at seconds since start):"
  cat "$rss"
} | tee "$out/summary.txt"
