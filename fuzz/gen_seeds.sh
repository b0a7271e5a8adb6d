#!/usr/bin/env bash
# Writes the seed corpora under fuzz/corpus/<target> (ignored by git):
#   npz, blender_json, ngp_json, image, colmap_bin, colmap_text  by the seedgen program,
#   checkpoint                          real checkpoints of both presets, trained for a few
#                                       steps on the built-in scene by the `nerf` binary.
# Usage: fuzz/gen_seeds.sh [NERF_BINARY]   (default: builds it with `cargo build -p nerf-cli`)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
corpus="$here/corpus"
mkdir -p "$corpus"
cargo run --quiet --manifest-path "$here/Cargo.toml" -p seedgen -- "$corpus"

nerf="${1:-}"
if [ -z "$nerf" ]; then
    (cd "$here/.." && cargo build --quiet --release -p nerf-cli)
    nerf="${CARGO_TARGET_DIR:-$here/../target}/release/nerf"
fi
runs="$(mktemp -d)"
trap 'rm -rf "$runs"' EXIT
"$nerf" train builtin:procedural:16 --preset spec --iters 2 --width 16 --depth 2 \
    --feature 8 --colour-width 8 --pos-freqs 2 --dir-freqs 1 --batch-rays 16 --samples 4 \
    --no-eval --out "$runs/spec" > /dev/null
"$nerf" train builtin:procedural:16 --preset fast --iters 2 --log2-table-size 6 --levels 2 \
    --no-eval --out "$runs/fast" > /dev/null
mkdir -p "$corpus/checkpoint"
cp "$runs/spec/checkpoint.safetensors" "$corpus/checkpoint/spec.safetensors"
cp "$runs/fast/checkpoint.safetensors" "$corpus/checkpoint/fast.safetensors"
ls -l "$corpus/checkpoint"
