#!/usr/bin/env bash
# Where a command's CPU time goes, by kernel: the self time of the hash grid, the matrix
# products, the MLP's other passes, marching, compositing, page faults and memset/memcpy, from
# `perf record` (the cpu-clock event works in VMs without hardware counters). Complements
# the stage timers of `cargo run --release -p nerf --example fast_profile` (wall time per stage
# of a step and of a frame): self time needs no call graph, so work on rayon's threads counts.
#
#   benches/profile/kernels.sh OUT.txt -- COMMAND ARGS...
#   e.g. benches/profile/kernels.sh /tmp/k.txt -- target/release/examples/fast_profile DATA 60
#
# NERF_SIMD forces the kernel path as usual; the report's first line names it.
set -euo pipefail
out="$1"; shift
[ "$1" = "--" ] && shift
data="$(mktemp --suffix=.perf)"
trap 'rm -f "$data"' EXIT
perf record -q -e cpu-clock -F 499 -o "$data" -- "$@" >/dev/null
perf report -i "$data" --no-children --stdio --sort sym --percent-limit 0.05 2>/dev/null \
  | python3 "$(dirname "$0")/kernels.py" "${NERF_SIMD:-best}" > "$out"
cat "$out"
