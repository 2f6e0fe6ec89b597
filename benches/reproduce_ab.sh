#!/usr/bin/env bash
# `backstep reproduce` against a baseline in the same run (issue 25, last row): each binary
# given runs the whole report on `--threads 2`, interleaved over ROUNDS rounds (default 1),
# and the script prints each run's wall and CPU time (`/usr/bin/time`), where the time of
# every section went (its stderr stamped with the seconds since the start), and whether the
# report's files came out the same as the first binary's (`diff -rq`). Build the baseline
# from another commit first:
#
#   git worktree add /tmp/base BASE && (cd /tmp/base && cargo build --release)
#   ROUNDS=2 bash benches/reproduce_ab.sh /tmp/base/target/release/backstep target/release/backstep
#
# Each run takes minutes on two cores; run it on an idle machine (wall time is what the goal
# names, and a shared machine's other work shows in it). Nothing is asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -gt 0 ] || set -- target/release/backstep
ROUNDS=${ROUNDS:-1}
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(grep -m1 'cpu MHz' /proc/cpuinfo | cut -d: -f2 | xargs) MHz, load $(cut -d' ' -f1-3 /proc/loadavg)"

# Prints each stderr line prefixed by the seconds since the start (progress lines that end
# in a carriage return only when they are a section's last).
stamp() {
    python3 -c '
import sys, time
t0 = time.time()
line = ""
for ch in iter(lambda: sys.stdin.read(1), ""):
    if ch in "\r\n":
        if line.strip():
            print(f"{time.time() - t0:8.2f} {line}", flush=True)
        line = ""
    else:
        line += ch
'
}

# The sections of a stamped log and the seconds to each one's last line, in order.
sections() {
    python3 -c '
import re, sys
last, ends = 0.0, []
for row in open(sys.argv[1]):
    t, message = float(row[:8]), row[9:].strip()
    key = re.sub(r"(\d+/\d+( runs| paths)?|: s = .*|\(.*\))", "", message).strip(" :")
    if ends and ends[-1][0] == key:
        ends[-1][1] = t
    else:
        ends.append([key, t])
for key, t in ends:
    print(f"  {t - last:7.2f} s  {key[:90]}")
    last = t
' "$1"
}

for round in $(seq 1 "$ROUNDS"); do
    k=0
    for bin in "$@"; do
        k=$((k + 1))
        dir="$OUT/$round-$k"
        /usr/bin/time -f "%e %U %S" -o "$OUT/time" "$bin" reproduce --out "$dir" --threads 2 \
            2> >(stamp > "$OUT/log") > /dev/null
        sleep 1
        read -r wall user sys < "$OUT/time"
        same=""
        if [ "$k" -gt 1 ]; then
            if diff -rq "$OUT/$round-1" "$dir" > "$OUT/diff"; then
                same=", the same files as the first binary's"
            else
                same=", differs from the first binary's in $(wc -l < "$OUT/diff") files"
            fi
        fi
        echo "round $round, $bin: ${wall} s wall, ${user} s user, ${sys} s sys${same}"
        sections "$OUT/log"
    done
done
