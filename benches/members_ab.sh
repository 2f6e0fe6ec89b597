#!/usr/bin/env bash
# Members in batches against a baseline binary (SPEC 6.1): ensembles of several
# configurations run by both binaries, their summaries compared as text with `wall_ms` left
# out. A change that must not move a member's numbers (a refactor of `sim::batch`, of the
# lane kernels, of the metrics in lanes) prints "same" for every line; any "DIFF" names the
# configuration. The configurations cover both presets, the v1 loop, a control period of
# four steps, samples at every step, violated state constraints (the run going on and
# stopping) and crossed barriers. Build the baseline from another commit first:
#
#   git worktree add /tmp/base BASE && (cd /tmp/base && cargo build --release)
#   bash benches/members_ab.sh /tmp/base/target/release/backstep target/release/backstep
#
# Exits 1 when a configuration differs. Timing is not its business (see
# benches/reproduce_ab.sh and benches/instructions.sh).
set -uo pipefail
[ $# -eq 2 ] || { echo "usage: $0 BASE NEW" >&2; exit 2; }
A=$1
B=$2
fail=0
configs=(
 "--preset example1 --set ensemble={\"runs\":24,\"seed\":3}"
 "--preset example2 --set ensemble={\"runs\":24,\"seed\":3}"
 "--preset example1 --set constraints.kc=[1.02,0.5] --set ensemble={\"runs\":12,\"seed\":5}"
 "--preset example1 --set constraints.kc=[1.02,0.5] --set sim.on_state_violation=\"stop\" --set ensemble={\"runs\":12,\"seed\":5}"
 "--preset example1 --set controller.kb=[0.1,0.5] --set ensemble={\"runs\":10,\"seed\":2}"
 "--preset example1 --set sim.control_dt=0.004 --set ensemble={\"runs\":10,\"seed\":9}"
 "--preset example1 --set sim.scheme=\"euler_maruyama\" --set ensemble={\"runs\":10,\"seed\":9}"
 "--preset example2 --set sim.scheme=\"euler_maruyama\" --set sim.control_dt=0 --set ensemble={\"runs\":9,\"seed\":1}"
 "--preset example1 --set sim.sample_dt=0.001 --set ensemble={\"runs\":6,\"seed\":4}"
)
for c in "${configs[@]}"; do
  oa=$(BACKSTEP_THREADS=2 $A simulate $c --format summary 2>/dev/null | sed 's/"wall_ms":[^,}]*//g')
  ob=$(BACKSTEP_THREADS=2 $B simulate $c --format summary 2>/dev/null | sed 's/"wall_ms":[^,}]*//g')
  st=$(echo "$oa" | grep -o '"status_counts":{[^}]*}')
  if [ -n "$oa" ] && [ "$oa" == "$ob" ]; then echo "same  $c  $st"; else echo "DIFF  $c"; fail=1; fi
done
exit $fail
