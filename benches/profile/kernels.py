"""Reads `perf report --no-children --sort sym` on stdin; prints the self-time share of each
group of symbols (a symbol counts in the first group whose pattern it matches)."""
import re
import sys

GROUPS = [
    ("hash grid", r"encoding::hashgrid"),
    ("spherical harmonics / positional encoding", r"encoding::(sh|positional|sincospi)"),
    ("matrix products (mlp::gemm, and the old matrixmultiply fallback)", r"^(mlp::gemm::|matrixmultiply::)"),
    ("MLP other passes (activations, bias sums, copies)", r"^mlp::"),
    ("marching and occupancy (sampling)", r"^sampling::"),
    ("compositing (volume)", r"^volume::"),
    ("nerf (bookkeeping, gathers of samples)", r"^nerf::"),
    ("closures (rayon bodies, not attributed)", r"core::ops::function"),
    ("rayon / crossbeam scheduling", r"rayon|crossbeam|sched_yield"),
    ("memset / memcpy", r"__mem(set|move|cpy)"),
    ("kernel (page faults, scheduling)", r"^\[k\]"),
]

rows = []
for line in sys.stdin:
    m = re.match(r"\s*([\d.]+)%\s+\[([.k])\]\s+(.+?)\s*$", line)
    if m:
        sym = m.group(3) if m.group(2) == "." else "[k] " + m.group(3)
        rows.append((float(m.group(1)), sym))

shares = {g: 0.0 for g, _ in GROUPS}
other = 0.0
for pct, sym in rows:
    for g, pat in GROUPS:
        if re.search(pat, sym):
            shares[g] += pct
            break
    else:
        other += pct

print(f"kernel path: {sys.argv[1] if len(sys.argv) > 1 else 'best'} (NERF_SIMD; 'best' = simd::best())")
print("| where | self time, % of CPU samples |")
print("| --- | ---: |")
for g, _ in GROUPS:
    print(f"| {g} | {shares[g]:.1f} |")
print(f"| other | {other:.1f} |")
