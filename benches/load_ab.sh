#!/usr/bin/env bash
# Interleaved bursts against two server binaries (issue 25 point 4): each round starts
# `backstep serve --workers 2` from BASE, then from NEW, each on a fresh data folder, and runs
# the load bench's burst against it; the machine's split, the share inside the server and the
# bound from the runs' own CPU time are printed for every burst.
#
#   cargo bench --profile dev --bench load --no-run     # its "Executable" line is LOAD
#   bash benches/load_ab.sh BASE NEW LOAD [JOBS=200] [ROUNDS=3] [PORT=18091]
set -euo pipefail
base=$1 new=$2 load=$3 jobs=${4:-200} rounds=${5:-3} port=${6:-18091}
for round in $(seq 1 "$rounds"); do
  for which in base new; do
    binary=$base
    [ "$which" = new ] && binary=$new
    data=$(mktemp -d)
    "$binary" serve --addr "127.0.0.1:$port" --data "$data" --workers 2 >"$data.log" 2>&1 &
    server=$!
    for _ in $(seq 1 50); do
      curl -fs "http://127.0.0.1:$port/api/health" >/dev/null && break
      sleep 0.1
    done
    echo "== round $round $which $(date +%T), load $(cut -d' ' -f1 /proc/loadavg)"
    "$load" --bench "http://127.0.0.1:$port" --burst "$jobs" --latency 0 --cancel 0 \
      --clients 0 --server-pid "$server" --format binary
    kill "$server"
    wait "$server" 2>/dev/null || true
    rm -rf "$data" "$data.log"
  done
done
