#!/usr/bin/env bash
# Issue 12's figures on this machine, each in the same run as its reference, one after the
# other (never two timed jobs at once: PyTorch at 2 threads slows down far more than its lost
# share of the CPU when anything else runs):
#   1. the 2D field step (10,000 pixels, 4 x 256): PyTorch, then `--bench field2d`;
#   2. the spec NeRF step (10,000 rays x 64 samples): PyTorch, then `--bench nerf_step`;
#   3. the fast preset on lego: s/step, per-stage profile, validation PSNR after 60 s and
#      render s/frame (`--example fast_profile`), the reference being its targets.
# Our figures run once per kernel path in PATHS (default: the best this CPU has; e.g.
# PATHS="avx2 avx512" on an AVX-512 machine to measure the forced AVX2 path too).
#
#   benches/torch/compare.sh            (PY=python with torch; NERF_DATA_DIR=...; OUT=dir)
set -euo pipefail
cd "$(dirname "$0")/../.."
PY="${PY:-/root/.venvs/torch-ref/bin/python}"
DATA="${NERF_DATA_DIR:-../shared/data}"
OUT="${OUT:-runs/compare}"
PATHS="${PATHS:-$(cargo run -q --release -p simd --example paths | tail -1)}"
SKIP_TORCH="${SKIP_TORCH:-0}"
mkdir -p "$OUT"
log() { printf '\n==> %s (load %s)\n' "$*" "$(cut -d' ' -f1-3 /proc/loadavg)"; }

lscpu | grep -E "Model name|Flags" | sed 's/Flags:.*\(avx512f\).*/Flags: ... avx512f .../' | cut -c1-120
cargo build -q --release -p nerf-cli
cargo build -q --release -p nerf --example fast_profile
cargo bench -q -p benches --bench field2d --bench nerf_step --no-run 2>/dev/null

if [ "$SKIP_TORCH" != 1 ]; then
  log "PyTorch: field2d"
  "$PY" benches/torch/reference.py --figure field2d --json "$OUT/torch.jsonl"
fi
for p in $PATHS; do
  log "ours, NERF_SIMD=$p: field2d"
  NERF_SIMD="$p" cargo bench -q -p benches --bench field2d 2>/dev/null \
    | grep -E "kernels:|field2d_spec_step_10000:" | tee -a "$OUT/ours-$p.txt"
done

if [ "$SKIP_TORCH" != 1 ]; then
  log "PyTorch: spec NeRF step at 10,000 rays"
  "$PY" benches/torch/reference.py --figure nerf_spec --rays 10000 --json "$OUT/torch.jsonl"
fi
for p in $PATHS; do
  log "ours, NERF_SIMD=$p: spec NeRF step at 10,000 rays"
  NERF_SIMD="$p" cargo bench -q -p benches --bench nerf_step 2>/dev/null | tee -a "$OUT/ours-$p.txt"
done

for p in $PATHS; do
  log "ours, NERF_SIMD=$p: fast preset on lego, 60 s"
  NERF_SIMD="$p" target/release/examples/fast_profile "$DATA/lego_200x200.npz" 60 \
    | tee -a "$OUT/ours-$p.txt"
done
log "done: $OUT"
