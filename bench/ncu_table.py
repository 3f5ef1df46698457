#!/usr/bin/env python3
"""Per-kernel table of an ncu run of scene_bench against the card's ceilings (issue 8).

Reads the output of

  ncu --print-summary per-kernel --metrics gpu__time_duration.sum,dram__bytes_read.sum,
      dram__bytes_write.sum,lts__t_bytes.sum scene_bench SCENE ... --steps N --profile

(bench/gpu_walk.sh MODE=final writes it) and, optionally, `bench/bandwidth`'s output for
the DRAM ceiling (a large device-to-device copy, read + write). Prints a Markdown table:
each kernel's time per step, its share of the step's kernel time, the DRAM and L2
bandwidth it reached, the DRAM bandwidth as a share of the ceiling and, for the
neighbour passes, neighbour pairs evaluated per second (particles times the average
neighbour count that scene_bench prints, one pair evaluation per neighbour per pass).

  python3 bench/ncu_table.py NCU_FILE [--bandwidth BANDWIDTH_FILE] [--steps N]

The steps are read from scene_bench's own line ("(N steps)") unless --steps is given.
Exits 2 with a message naming the file if it holds no kernel summary.
"""
import argparse
import re
import sys

UNITS = {"byte": 1.0, "Kbyte": 1e3, "Mbyte": 1e6, "Gbyte": 1e9, "Tbyte": 1e12,
         "ns": 1e-9, "us": 1e-6, "usecond": 1e-6, "ms": 1e-3, "msecond": 1e-3, "s": 1.0,
         "nsecond": 1e-9, "second": 1.0}
PAIR_PASSES = ("DensityPass", "ForcesPass")  # ForcesIntegratePassT<ForcesPassT<..>> too


def fail(msg):
    print(f"ncu_table: {msg}", file=sys.stderr)
    sys.exit(2)


def short_name(sig):
    """A readable kernel name: the pass of a Spindrift launch, the CUB kernel's name."""
    m = re.search(r"team_kernel(?:_dev)?<\d+, sph::(.*?)>\(", sig)
    if m:
        return "team " + m.group(1).replace("sph::", "")
    m = re.search(r"generic_kernel(?:_dev)?<sph::([A-Za-z0-9_]+)", sig)
    if m:
        return m.group(1)
    m = re.search(r"(cub::\w+)", sig)
    if m:
        return m.group(1)
    return sig.split("(")[0][-60:]


def parse(path):
    try:
        text = open(path, encoding="utf-8", errors="replace").read()
    except OSError as e:
        fail(f"cannot read {path}: {e.strerror}")
    info = {}
    m = re.search(r"particles (\d+)\s+avg neighbours ([0-9.]+)", text)
    if m:
        info["particles"], info["neighbours"] = int(m.group(1)), float(m.group(2))
    m = re.search(r"\((\d+) steps\)", text)
    if m:
        info["steps"] = int(m.group(1))
    m = re.search(r"device (NVIDIA[^\n]*)", text)
    info["card"] = m.group(1).strip() if m else "unknown card"
    # Per kernel name: launches and each metric's sum over them. ncu lists launches of one
    # pass with other grid sizes (another lane count, a decision step's extra passes)
    # apart; they are summed into one row per name.
    kernels = {}
    cur = calls = None
    for line in text.splitlines():
        km = re.match(r"^  (\S.*\)) \((\d+), 1, 1\)x\((\d+), 1, 1\), Device \d+, CC [0-9.]+, Invocations (\d+)", line)
        if km:
            name, calls = short_name(km.group(1)), int(km.group(4))
            cur = kernels.setdefault(name, {"calls": 0, "sum": {}})
            cur["calls"] += calls
            continue
        mm = re.match(r"^\s+(\w[\w.]*)\s+(\S+)\s+([0-9.,]+)\s+([0-9.,]+)\s+([0-9.,]+)\s*$", line)
        if mm and cur is not None and mm.group(2) in UNITS:
            avg = float(mm.group(5).replace(",", "")) * UNITS[mm.group(2)]
            cur["sum"][mm.group(1)] = cur["sum"].get(mm.group(1), 0.0) + avg * calls
    if not kernels:
        fail(f"{path} holds no per-kernel summary (was ncu run with --print-summary per-kernel?)")
    return info, kernels


def ceiling(path):
    if not path:
        return None
    try:
        text = open(path, encoding="utf-8", errors="replace").read()
    except OSError as e:
        fail(f"cannot read {path}: {e.strerror}")
    m = re.search(r"d2d copy: [0-9.]+ ms, ([0-9.]+) GB/s", text)
    if not m:
        fail(f"{path} has no 'd2d copy: ... GB/s' line (bench/bandwidth's output)")
    return float(m.group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("ncu_file")
    ap.add_argument("--bandwidth", help="bench/bandwidth's output, for the DRAM ceiling")
    ap.add_argument("--steps", type=int, help="profiled steps (default: scene_bench's line)")
    a = ap.parse_args()
    info, kernels = parse(a.ncu_file)
    steps = a.steps or info.get("steps")
    if not steps:
        fail(f"{a.ncu_file} does not say how many steps were profiled; give --steps")
    ceil = ceiling(a.bandwidth)
    pairs = info.get("particles", 0) * info.get("neighbours", 0.0)
    rows = []
    for name, k in kernels.items():
        m = {key: v / k["calls"] for key, v in k["sum"].items()}  # per launch
        t = m.get("gpu__time_duration.sum")
        if not t:
            continue
        dram = None
        if "dram__bytes_read.sum" in m:
            dram = m["dram__bytes_read.sum"] + m.get("dram__bytes_write.sum", 0.0)
        l2 = m.get("lts__t_bytes.sum")
        rows.append((name, k["calls"] / steps, t, t * k["calls"] / steps, dram / t if dram is not None else None,
                     l2 / t if l2 is not None else None, any(p in name for p in PAIR_PASSES)))
    total = sum(r[3] for r in rows)
    rows.sort(key=lambda r: -r[3])
    print(f"{info['card']}; {info.get('particles', '?')} particles, {info.get('neighbours', '?')} neighbours "
          f"on average; {steps} profiled steps; kernel time {total * 1e6:.1f} us per step"
          + (f"; DRAM ceiling {ceil:.0f} GB/s (d2d copy)" if ceil else ""))
    print()
    print("| kernel | launches per step | us per launch | us per step | share | DRAM GB/s | of ceiling | L2 GB/s | pairs/s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, lps, t, ps, dram_bw, l2_bw, is_pair in rows:
        of = f"{100 * dram_bw / 1e9 / ceil:.1f} %" if (ceil and dram_bw is not None) else ""
        drs = f"{dram_bw / 1e9:.0f}" if dram_bw is not None else ""
        l2s = f"{l2_bw / 1e9:.0f}" if l2_bw is not None else ""
        pr = f"{pairs / t:.2e}" if (is_pair and pairs) else ""
        print(f"| {name} | {lps:g} | {t * 1e6:.1f} | {ps * 1e6:.1f} | {100 * ps / total:.1f} % | "
              f"{drs} | {of} | {l2s} | {pr} |")


if __name__ == "__main__":
    main()
