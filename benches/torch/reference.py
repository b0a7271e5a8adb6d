#!/usr/bin/env python3
"""PyTorch CPU reference figures for the course spec (DESIGN.md, "Reference figures").

Measures, in float32 on the CPU with torch.set_num_threads(T):

  field2d    one training step of the course's 2D field: 10,000 random pixels, PE L=10
             (42 features), MLP 42-256-256-256-3 (ReLU, sigmoid out), MSE, Adam lr 1e-2.
             The step timed = sampling + PE + forward + backward + Adam.
  nerf_spec  one training step of the course's NeRF: R rays x 64 stratified samples in
             [2, 6], PE L=10 (63) for positions and L=4 (27) for directions, 8 layers of
             256 with the encoded position concatenated again before layer 5, ReLU density
             head, a 256 feature, colour branch 256+27 -> 128 -> 3 sigmoid, volume rendering
             C = sum T_i (1 - exp(-sigma_i delta_i)) c_i, MSE, Adam lr 5e-4.
             The step timed = stratified sampling + points + PE + forward + compositing +
             backward + Adam.

Data are random (seeded) tensors of the right shapes: no dataset is needed. Models are
initialised by PyTorch's default nn.Linear init.

Each figure runs in its own child process (unless --no-isolate) so that its peak RSS
(resource.getrusage ru_maxrss) is its own. One JSON line per figure goes to stdout (and is
appended to --json FILE).

Usage:
  python benches/torch/reference.py                       # field2d, then nerf_spec at 10,000 rays
  python benches/torch/reference.py --figure field2d
  python benches/torch/reference.py --figure nerf_spec --rays 1024 --steps 2
  python benches/torch/reference.py --rays 1024 10000 --threads 2 --json torch.jsonl
"""

import argparse
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time

FIGURES = ("field2d", "nerf_spec")


# ----------------------------------------------------------------------------- environment


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cpu_flags():
    """The x86 vector flags that matter for the kernels (empty elsewhere)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    have = set(line.split(":", 1)[1].split())
                    want = ("avx2", "fma", "avx512f", "avx512bw", "avx512vl", "avx512_bf16", "amx_tile")
                    return [w for w in want if w in have]
    except OSError:
        pass
    return []


def peak_rss_bytes():
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # Linux reports KiB, macOS bytes.
    return kb if sys.platform == "darwin" else kb * 1024


def loadavg():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def env_record(torch, threads):
    return {
        "torch": torch.__version__,
        "threads": threads,
        "torch_threads": torch.get_num_threads(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "mkldnn": bool(torch.backends.mkldnn.is_available()),
        "cpu_model": cpu_model(),
        "cpu_flags": cpu_flags(),
        "python": platform.python_version(),
        "dtype": "float32",
        "device": "cpu",
    }


# ----------------------------------------------------------------------------- models


def positional_encoding(torch, x, levels):
    """[x, sin(2^0 pi x), cos(2^0 pi x), ..., sin(2^(L-1) pi x), cos(2^(L-1) pi x)]."""
    out = [x]
    for i in range(levels):
        f = (2.0 ** i) * math.pi
        out.append(torch.sin(f * x))
        out.append(torch.cos(f * x))
    return torch.cat(out, dim=-1)


def build_field2d(nn, freqs=10, width=256):
    d_in = 2 + 2 * 2 * freqs  # 42
    return nn.Sequential(
        nn.Linear(d_in, width), nn.ReLU(),
        nn.Linear(width, width), nn.ReLU(),
        nn.Linear(width, width), nn.ReLU(),
        nn.Linear(width, 3), nn.Sigmoid(),
    )


def build_nerf(torch, nn, pos_freqs=10, dir_freqs=4, width=256, depth=8, skip=4, color_width=128):
    d_pos = 3 + 3 * 2 * pos_freqs  # 63
    d_dir = 3 + 3 * 2 * dir_freqs  # 27

    class NerfSpec(nn.Module):
        def __init__(self):
            super().__init__()
            layers = []
            for i in range(depth):
                if i == 0:
                    fan_in = d_pos
                elif i == skip:
                    fan_in = width + d_pos  # layer 5 takes 256 + 63
                else:
                    fan_in = width
                layers.append(nn.Linear(fan_in, width))
            self.layers = nn.ModuleList(layers)
            self.sigma = nn.Linear(width, 1)
            self.feature = nn.Linear(width, width)
            self.color1 = nn.Linear(width + d_dir, color_width)
            self.color2 = nn.Linear(color_width, 3)

        def forward(self, gx, gd):
            h = gx
            for i, layer in enumerate(self.layers):
                if i == skip:
                    h = torch.cat([h, gx], dim=-1)
                h = torch.relu(layer(h))
            sigma = torch.relu(self.sigma(h)).squeeze(-1)
            feat = self.feature(h)
            c = torch.relu(self.color1(torch.cat([feat, gd], dim=-1)))
            rgb = torch.sigmoid(self.color2(c))
            return sigma, rgb

    return NerfSpec(), d_pos, d_dir


def linear_macs(model, nn):
    return sum(m.in_features * m.out_features for m in model.modules() if isinstance(m, nn.Linear))


# ----------------------------------------------------------------------------- figures


def timed_steps(torch, step, warmup, steps):
    for _ in range(warmup):
        step()
    times = []
    loss = None
    for _ in range(steps):
        t0 = time.perf_counter()
        loss = step()
        times.append(time.perf_counter() - t0)
    return times, loss


def run_field2d(torch, args):
    nn = torch.nn
    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed + 1)
    h = w = args.image_size
    image = torch.rand(h, w, 3, generator=gen)  # a random "photograph" in [0, 1]
    model = build_field2d(nn)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    batch = args.pixels
    loss_fn = nn.MSELoss()

    def step():
        # sampling: random pixels, their centres as coordinates in [0, 1]
        u = torch.randint(0, w, (batch,), generator=gen)
        v = torch.randint(0, h, (batch,), generator=gen)
        coords = torch.stack([(u.float() + 0.5) / w, (v.float() + 0.5) / h], dim=-1)
        target = image[v, u]
        x = positional_encoding(torch, coords, 10)
        pred = model(x)
        loss = loss_fn(pred, target)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return loss.item()

    times, loss = timed_steps(torch, step, args.field_warmup, args.field_steps)
    macs = linear_macs(model, nn)
    flop = 6.0 * macs * batch  # forward 2, backward 4 per MAC
    med = statistics.median(times)
    return {
        "figure": "field2d",
        "pixels": batch,
        "image": [h, w],
        "freqs": 10,
        "layers": "42-256-256-256-3",
        "params": sum(p.numel() for p in model.parameters()),
        "lr": 1e-2,
        "warmup": args.field_warmup,
        "steps": args.field_steps,
        "median_s": round(med, 5),
        "min_s": round(min(times), 5),
        "max_s": round(max(times), 5),
        "times_s": [round(t, 5) for t in times],
        "model_gflop_per_step": round(flop / 1e9, 3),
        "gflops_at_median": round(flop / med / 1e9, 1),
        "last_loss": loss,
    }


def random_rays(torch, n, gen):
    """Origins on a sphere of radius 4 looking roughly at the origin, unit directions."""
    o = torch.randn(n, 3, generator=gen)
    o = 4.0 * o / o.norm(dim=-1, keepdim=True)
    target = 0.5 * torch.randn(n, 3, generator=gen)
    d = target - o
    d = d / d.norm(dim=-1, keepdim=True)
    return o, d


def run_nerf_spec(torch, args, rays):
    nn = torch.nn
    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed + 2)
    model, d_pos, d_dir = build_nerf(torch, nn)
    opt = torch.optim.Adam(model.parameters(), lr=5e-4)
    s = args.samples
    near, far = 2.0, 6.0
    # A pool of random rays and pixel colours; each step takes a random batch of them.
    pool = max(rays * 4, 40_000)
    pool_o, pool_d = random_rays(torch, pool, gen)
    pool_c = torch.rand(pool, 3, generator=gen)
    bins = torch.arange(s, dtype=torch.float32)

    def step():
        idx = torch.randint(0, pool, (rays,), generator=gen)
        o, d, c_gt = pool_o[idx], pool_d[idx], pool_c[idx]
        # stratified samples: one uniform draw in each of s equal bins of [near, far]
        u = torch.rand(rays, s, generator=gen)
        t = near + (far - near) * (bins + u) / s  # [R, S]
        x = o[:, None, :] + t[..., None] * d[:, None, :]  # [R, S, 3]
        gx = positional_encoding(torch, x.reshape(-1, 3), 10)  # [R*S, 63]
        gd = positional_encoding(torch, d, 4)  # [R, 27]
        gd = gd[:, None, :].expand(rays, s, d_dir).reshape(-1, d_dir)
        sigma, rgb = model(gx, gd)
        sigma = sigma.view(rays, s)
        rgb = rgb.view(rays, s, 3)
        # volume rendering
        delta = torch.cat([t[:, 1:] - t[:, :-1], torch.full((rays, 1), 1e10)], dim=-1)
        alpha = 1.0 - torch.exp(-sigma * delta)
        trans = torch.exp(-torch.cumsum(sigma * delta, dim=-1))
        trans = torch.cat([torch.ones(rays, 1), trans[:, :-1]], dim=-1)  # T_i, T_1 = 1
        weights = trans * alpha
        color = (weights[..., None] * rgb).sum(dim=1)  # [R, 3]
        loss = torch.mean((color - c_gt) ** 2)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return loss.item()

    steps = args.steps if args.steps is not None else (3 if rays >= 4096 else 5)
    times, loss = timed_steps(torch, step, args.nerf_warmup, steps)
    macs = linear_macs(model, nn)
    flop = 6.0 * macs * rays * s
    med = statistics.median(times)
    rss = peak_rss_bytes()
    return {
        "figure": "nerf_spec",
        "rays": rays,
        "samples": s,
        "near_far": [near, far],
        "pos_freqs": 10,
        "dir_freqs": 4,
        "params": sum(p.numel() for p in model.parameters()),
        "lr": 5e-4,
        "warmup": args.nerf_warmup,
        "steps": steps,
        "median_s": round(med, 4),
        "min_s": round(min(times), 4),
        "max_s": round(max(times), 4),
        "times_s": [round(t, 4) for t in times],
        "model_mflop_per_sample": round(6.0 * macs / 1e6, 3),
        "model_tflop_per_step": round(flop / 1e12, 3),
        "gflops_at_median": round(flop / med / 1e9, 1),
        "peak_rss_bytes": rss,
        "peak_rss_gb": round(rss / 1e9, 2),
        "last_loss": loss,
    }


# ----------------------------------------------------------------------------- driver


def run_one(args, figure, rays):
    import torch

    torch.set_num_threads(args.threads)
    torch.set_default_dtype(torch.float32)
    load_before = loadavg()
    t0 = time.time()
    if figure == "field2d":
        rec = run_field2d(torch, args)
    else:
        rec = run_nerf_spec(torch, args, rays)
    if "peak_rss_bytes" not in rec:
        rss = peak_rss_bytes()
        rec["peak_rss_bytes"] = rss
        rec["peak_rss_gb"] = round(rss / 1e9, 3)
    rec.update(env_record(torch, args.threads))
    rec["isolated"] = not args.no_isolate
    rec["loadavg_before"] = load_before
    rec["loadavg_after"] = loadavg()
    rec["wall_s"] = round(time.time() - t0, 2)
    rec["utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    rec["seed"] = args.seed
    return rec


def jobs(args):
    out = []
    for fig in args.figure:
        if fig == "field2d":
            out.append((fig, None))
        else:
            out.extend((fig, r) for r in args.rays)
    return out


def child_argv(args, figure, rays):
    argv = [sys.executable, os.path.abspath(__file__), "--_child", "--figure", figure,
            "--threads", str(args.threads), "--seed", str(args.seed),
            "--pixels", str(args.pixels), "--image-size", str(args.image_size),
            "--field-steps", str(args.field_steps), "--field-warmup", str(args.field_warmup),
            "--samples", str(args.samples), "--nerf-warmup", str(args.nerf_warmup)]
    if rays is not None:
        argv += ["--rays", str(rays)]
    if args.steps is not None:
        argv += ["--steps", str(args.steps)]
    return argv


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--figure", nargs="+", choices=FIGURES, default=list(FIGURES),
                   help="which figures to measure (default: both)")
    p.add_argument("--threads", type=int, default=2, help="torch.set_num_threads (default 2)")
    p.add_argument("--rays", type=int, nargs="+", default=[10_000],
                   help="nerf_spec rays per step; several values give several figures (default 10000)")
    p.add_argument("--steps", type=int, default=None,
                   help="nerf_spec timed steps (default 3 at >= 4096 rays, else 5)")
    p.add_argument("--nerf-warmup", type=int, default=1, help="nerf_spec warm-up steps (default 1)")
    p.add_argument("--samples", type=int, default=64, help="nerf_spec samples per ray (default 64)")
    p.add_argument("--pixels", type=int, default=10_000, help="field2d pixels per step (default 10000)")
    p.add_argument("--image-size", type=int, default=512, help="field2d random image side (default 512)")
    p.add_argument("--field-steps", type=int, default=30, help="field2d timed steps (default 30)")
    p.add_argument("--field-warmup", type=int, default=5, help="field2d warm-up steps (default 5)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", metavar="FILE", help="also append the JSON lines to FILE")
    p.add_argument("--no-isolate", action="store_true",
                   help="run every figure in this process (peak RSS is then the process's so far)")
    p.add_argument("--_child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()

    if args.threads < 1:
        p.error("--threads must be >= 1")
    # OpenMP/MKL pools read these at start; keep them in line with --threads.
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, str(args.threads))

    if args._child:
        fig = args.figure[0]
        rec = run_one(args, fig, args.rays[0] if fig == "nerf_spec" else None)
        print(json.dumps(rec), flush=True)
        return 0

    status = 0
    for fig, rays in jobs(args):
        if args.no_isolate:
            line = json.dumps(run_one(args, fig, rays))
        else:
            env = dict(os.environ, OMP_NUM_THREADS=str(args.threads), MKL_NUM_THREADS=str(args.threads))
            r = subprocess.run(child_argv(args, fig, rays), stdout=subprocess.PIPE, env=env, text=True)
            if r.returncode != 0:
                print(f"reference.py: {fig}{'' if rays is None else f' rays={rays}'} failed "
                      f"(exit {r.returncode})", file=sys.stderr)
                status = 1
                continue
            line = r.stdout.strip().splitlines()[-1]
        print(line, flush=True)
        if args.json:
            with open(args.json, "a") as f:
                f.write(line + "\n")
    return status


if __name__ == "__main__":
    sys.exit(main())
