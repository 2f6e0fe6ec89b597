#!/usr/bin/env bash
# Instructions a step of one run, counted by callgrind, which the load of a shared machine
# does not change (issue 25, point 1). For each binary given (default
# target/release/backstep) and each configuration below, the whole process of
#
#   backstep simulate --preset example1 [--set ...] --format summary
#
# runs under `valgrind --tool=callgrind`; the script prints the process's instructions
# (Ir) divided by the run's steps (t_end / dt + 1 = 50,001), and the marginal cost of a
# step: (Ir of the 50 s run - Ir of the same run at t_end = 1 s) / 49,000 steps, which
# leaves out start-up and validation. Give two binaries (a baseline built from another
# commit first) to compare them in the same run:
#
#   bash benches/instructions.sh /tmp/backstep-before target/release/backstep
#
# Configurations: `preset` is the default example1 preset (rk4, control_dt = dt = 1 ms,
# noise 0.1); `v1` the v1 loop (Euler–Maruyama, the law at every step). Needs valgrind
# (`apt-get install valgrind`). Nothing is asserted.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -gt 0 ] || set -- target/release/backstep
command -v valgrind >/dev/null || { echo "needs valgrind (apt-get install valgrind)" >&2; exit 1; }
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load $(cut -d' ' -f1-3 /proc/loadavg), $(valgrind --version)"

# Instructions of the whole process for one binary and extra arguments.
count() {
    local bin=$1
    shift
    local file="$OUT/callgrind.out.$RANDOM$RANDOM"
    valgrind --tool=callgrind --callgrind-out-file="$file" "$bin" simulate --preset example1 \
        "$@" --format summary >/dev/null 2>"$OUT/log" || { cat "$OUT/log" >&2; exit 1; }
    grep -E '^(summary|totals):' "$file" | head -1 | awk '{print $2}'
}

printf '%-28s %-8s %16s %14s %14s\n' binary config "Ir (process)" "Ir/step" "marginal/step"
for bin in "$@"; do
    for config in preset v1; do
        case $config in
            preset) args=() ;;
            v1) args=(--set sim.scheme='"euler_maruyama"') ;;
        esac
        whole=$(count "$bin" "${args[@]}")
        short=$(count "$bin" "${args[@]}" --set sim.t_end=1)
        awk -v b="$bin" -v c="$config" -v w="$whole" -v s="$short" 'BEGIN {
            printf "%-28s %-8s %16d %14.0f %14.0f\n", b, c, w, w / 50001, (w - s) / 49000 }'
    done
done
