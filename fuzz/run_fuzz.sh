#!/usr/bin/env bash
# Runs one fuzz target for SECONDS (default 600) with the memory limits of fuzz/README.md,
# at low priority, logging to /work/runs/fuzz-TARGET.log when that folder exists.
# Usage: fuzz/run_fuzz.sh TARGET [SECONDS]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
target="$1"
secs="${2:-600}"
mkdir -p "$here/corpus/$target" "$here/artifacts/$target"
cd "$here"
exec nice -n 10 cargo +nightly fuzz run "$target" ${FUZZ_TARGET_DIR:+--target-dir "$FUZZ_TARGET_DIR"} -- \
    -max_total_time="$secs" -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=30 \
    -print_final_stats=1
