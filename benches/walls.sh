#!/usr/bin/env bash
# The figures of the walls issue, against a server this script starts (and stops) on a
# temporary folder with `--validators 2`:
# - the validation time of a 40-point sweep at t_end = 20 s with a 990-character fault
#   effectiveness expression;
# - the server's CPU time in the 15 s after 8 heavy validations whose clients hung up after
#   0.3 s (a validation that is cancelled stops; one that is not keeps a thread busy);
# - its peak RSS (VmHWM) after 8 abandoned validations of a faulted 8-variant comparison.
#
#   bash benches/walls.sh [BINARY]     # default target/release/backstep, else target/debug
#
# Prints one line per figure with how it was taken. Nothing here is asserted. Needs curl.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-target/release/backstep}
[ -x "$BIN" ] || BIN=target/debug/backstep
PORT=${PORT:-18091}
URL=http://127.0.0.1:$PORT
DATA=$(mktemp -d)
trap 'kill $PID 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$DATA"' EXIT
"$BIN" serve --addr 127.0.0.1:$PORT --data "$DATA" --workers 2 --validators 2 >>"$DATA/log" 2>&1 &
PID=$!
until curl -sf "$URL/api/health" >/dev/null; do sleep 0.01; done
echo "machine: $(nproc) cores, $(uname -srm), load $(cut -d' ' -f1-3 /proc/loadavg); binary $BIN"

# kappa = 0.2 + 0.8 exp(-0.2 t), padded to 990 characters with terms that are zero.
KAPPA="0.2 + 0.8*exp(-0.2*t)"
while [ ${#KAPPA} -le 978 ]; do KAPPA="$KAPPA + 0*sin(t)"; done
while [ ${#KAPPA} -le 984 ]; do KAPPA="$KAPPA + 0*t"; done
while [ ${#KAPPA} -lt 990 ]; do KAPPA="$KAPPA+0"; done
echo "effectiveness expression: ${#KAPPA} characters"
FAULT="\"actuator\":{\"fault\":{\"onset\":10,\"effectiveness\":\"$KAPPA\",\"bias\":\"cos(x1)^2*x2\"}}"
SWEEP="{\"preset\":\"example1\",\"overrides\":{$FAULT,\"sim\":{\"t_end\":20},\"sweep\":{\"axes\":[{\"path\":\"controller.lambda.0\",\"lo\":3,\"hi\":12,\"points\":40}]}}}"
for k in 1 2 3; do
  curl -s -o /dev/null -w "40-point sweep, t_end 20, 990-character kappa: validated in %{time_total} s (HTTP %{http_code})\n" \
    -X POST "$URL/api/validate" -H 'content-type: application/json' -d "$SWEEP"
done

cpu() { awk '{print ($14 + $15) / 100}' /proc/$PID/stat; }
HEAVY="{\"preset\":\"example1\",\"overrides\":{$FAULT,\"sim\":{\"t_end\":2000,\"sample_dt\":1},\"sweep\":{\"axes\":[{\"path\":\"controller.lambda.0\",\"lo\":3,\"hi\":12,\"points\":1000}]}}}"
CLIENTS=()
for _ in $(seq 8); do
  curl -s -o /dev/null -m 0.3 -X POST "$URL/api/validate" -H 'content-type: application/json' -d "$HEAVY" &
  CLIENTS+=($!)
done
for client in "${CLIENTS[@]}"; do wait "$client" || true; done
BEFORE=$(cpu); sleep 15; AFTER=$(cpu)
echo "8 heavy validations abandoned after 0.3 s: $(awk -v a="$AFTER" -v b="$BEFORE" "BEGIN {print a - b}") s of server CPU in the next 15 s"
curl -s -o /dev/null -w "a trivial validation after them: %{time_total} s\n" -X POST "$URL/api/validate" \
  -H 'content-type: application/json' -d '{"preset":"example1"}'

VARIANTS=$(for k in 0 1 2 3 4 5 6 7; do printf '{"name":"v%d","overrides":{"controller":{"lambda":[%d,4]}}},' $k $((6 + k)); done)
COMPARE="{\"preset\":\"example1\",\"overrides\":{$FAULT,\"sim\":{\"t_end\":2000,\"sample_dt\":1},\"compare\":[${VARIANTS%,}]}}"
CLIENTS=()
for _ in $(seq 8); do
  curl -s -o /dev/null -m 0.3 -X POST "$URL/api/validate" -H 'content-type: application/json' -d "$COMPARE" &
  CLIENTS+=($!)
done
for client in "${CLIENTS[@]}"; do wait "$client" || true; done
sleep 5
awk '/VmHWM/ {printf "8 abandoned faulted 8-variant validations (t_end 2000 s, dt 1 ms): peak RSS %d MB\n", $2/1024}' /proc/$PID/status
curl -s -o /dev/null -w "the heavy validation (a 1000-point sweep, t_end 2000 s) when its client waits: %{time_total} s (HTTP %{http_code})\n" \
  -X POST "$URL/api/validate" -H 'content-type: application/json' -d "$HEAVY"
