#!/usr/bin/env bash
# Health latency and server memory under the heaviest valid load, and the figures of the
# hardening issue, against a server this script starts (and stops) on a temporary folder.
#
#   bash benches/hostile.sh [BINARY]     # default target/release/backstep, else target/debug
#
# Prints one line per measurement: what, the figure, and how it was taken. Timings depend
# on the machine and its load; nothing here is asserted. Needs curl.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-target/release/backstep}
[ -x "$BIN" ] || BIN=target/debug/backstep
PORT=${PORT:-18089}
URL=http://127.0.0.1:$PORT
DATA=$(mktemp -d)
trap 'kill $PID 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$DATA"' EXIT

start() {
  "$BIN" serve --addr 127.0.0.1:$PORT --data "$DATA" --workers 2 "$@" >>"$DATA/log" 2>&1 &
  PID=$!
  STARTED=$(date +%s.%N)
  until curl -sf "$URL/api/health" >/dev/null; do sleep 0.01; done
  echo "port open after $(echo "$(date +%s.%N) - $STARTED" | bc) s"
}
rss() { awk '/VmRSS|VmHWM/ {printf "%s %d MB  ", $1, $2/1024}' /proc/$PID/status; echo; }
post() { curl -s -o /dev/null -w '%{http_code} %{time_total}s' -X POST "$URL$1" -H 'content-type: application/json' -d "$2"; }
health_latency() {
  local times=()
  for _ in $(seq 20); do
    times+=("$(curl -s -o /dev/null -m 60 -w '%{time_total}' "$URL/api/health")")
    sleep 0.05
  done
  printf '%s\n' "${times[@]}" | sort -n | awk '{a[NR]=$1} END {printf "health over 20 requests: median %.1f ms, max %.1f ms\n", a[int((NR+1)/2)]*1000, a[NR]*1000}'
}
grid() { echo "{\"preset\":\"example1\",\"overrides\":{\"controller\":{\"networks\":[{\"inputs\":[\"x1\",\"yd\"],\"width\":2,\"grid\":{\"lo\":-5,\"hi\":5,\"per_axis\":$1}},{\"inputs\":[\"x1\",\"x2\",\"theta1\"],\"width\":2,\"grid\":{\"lo\":-5,\"hi\":5,\"per_axis\":7}}]}}}"; }

echo "machine: $(nproc) cores, $(uname -srm); binary $BIN"
start
rss

# 1. Sizes past every limit: answered 422 at once, nothing allocated.
for n in 100000000 1000000000000 18446744073709551615; do
  echo "validate per_axis=$n: $(post /api/validate "$(grid $n)")"
done
rss

# 2. The heaviest valid validation: a 973-character effectiveness expression tabulated at
# 2 million steps, for the base and 8 variants; four at once, health measured meanwhile.
TERM_='0.01*exp(-0.001*t)*cos(0.1*t)^2'
EFF="0.2"; while [ ${#EFF} -lt 940 ]; do EFF="$EFF + $TERM_"; done
VARIANTS=$(for k in 0 1 2 3 4 5 6 7; do printf '{"name":"v%d","overrides":{"controller":{"lambda":[%d,4]}}},' $k $((6 + k)); done)
HEAVY="{\"preset\":\"example1\",\"overrides\":{\"sim\":{\"t_end\":2000,\"sample_dt\":1,\"scheme\":\"euler_maruyama\"},\"actuator\":{\"fault\":{\"onset\":0,\"effectiveness\":\"$EFF\",\"bias\":\"0\"}},\"compare\":[${VARIANTS%,}]}}"
echo "heavy spec: effectiveness ${#EFF} characters, 9 variants, 2e6 steps"
for _ in 1 2 3 4; do (echo "  heavy validate: $(post /api/validate "$HEAVY")") & done
sleep 0.5
health_latency
wait
rss

# 3. A finished job of 100,001 samples read by 500 clients at once, and 16 slow readers.
ID=$(curl -s -X POST "$URL/api/jobs" -H 'content-type: application/json' \
  -d '{"preset":"example1","overrides":{"sim":{"t_end":100,"sample_dt":0.001}}}' | sed 's/.*"id":"\([^"]*\)".*/\1/')
until curl -s "$URL/api/jobs/$ID" | grep -q '"status":"completed"'; do sleep 0.2; done
for _ in $(seq 500); do
  curl -s -o /dev/null -w '%{http_code}\n' "$URL/api/jobs/$ID/trajectory" &
done >"$DATA/codes"
wait
echo "500 concurrent trajectory reads of a 100,001-sample job: $(sort "$DATA/codes" | uniq -c | tr '\n' ' ')"
rss
for _ in $(seq 16); do curl -s -o /dev/null --limit-rate 2k -m 20 "$URL/api/jobs/$ID/trajectory?format=csv" & done
sleep 5
echo -n "16 clients reading a trajectory at 2 KB/s: "; rss
health_latency
wait || true

# 4. Ten heavy jobs queued behind a long one, then a restart: time to an open port.
curl -s -o /dev/null -X POST "$URL/api/jobs" -H 'content-type: application/json' \
  -d '{"preset":"example1","overrides":{"sim":{"t_end":20000,"sample_dt":1}}}'
curl -s -o /dev/null -X POST "$URL/api/jobs" -H 'content-type: application/json' \
  -d '{"preset":"example1","overrides":{"sim":{"t_end":20000,"sample_dt":1}}}'
for _ in $(seq 10); do
  curl -s -o /dev/null -X POST "$URL/api/jobs" -H 'content-type: application/json' -d "$HEAVY"
done
echo -n "10 heavy jobs queued: "; rss
kill -TERM $PID; wait $PID || true
echo -n "restart with 12 unfinished jobs: "; start --grace 0
rss
