#!/usr/bin/env python3
"""Ablation benchmark over the paper's scenarios (Section 6) and the strategy choices.

Runs `spindrift run` once per configuration. Each configuration is the paper's
`split_merge` scene plus `--set` overrides. Writes `ablation.csv` with:
- wall time and ms/step;
- final and peak particle counts per level;
- splits and merges;
- quality against the high-resolution run at t = 0.5, 0.75 and 1.0 s: the difference in
  the front position and in the pillar force, from the probes.
It also writes `wall_vs_sim.png`, a plot like Fig. 4 (wall time against simulated time,
one line per configuration; needs matplotlib, otherwise the plot is skipped with a note).

The silhouette IoU and the depth differences of issue 7 need the renderer, which does not
exist yet; they are not computed here.

Usage: bench/ablation.py [--build build] [--backend cuda] [--out ablation_out]
                         [--end 2.0] [--scale N] [--only name,name]
--scale N sets resolution.target_count to N and N*8 for the runs that start low and
high: a quick run on the CPU, for instance --scale 4000 --end 0.5.
"""
import argparse
import csv
import os
import subprocess
import sys
import time

# name, scene, overrides
CONFIGS = [
    ("low_res", "low_res", []),
    ("high_res", "high_res", []),
    ("split_only", "split_only", []),
    ("split_merge", "split_merge", []),
    ("split_merge/turbulence_energy", "split_merge", ['strategies.split.type="turbulence_energy"']),
    ("split_merge/surface_only", "split_merge", ['strategies.split={type="surface_only"}']),
    ("split_merge/combined", "split_merge", ['strategies.split.type="combined"']),
    ("split_merge/center_of_mass", "split_merge", ['strategies.surface.type="center_of_mass"']),
    ("split_merge/cfl_simplified", "split_merge", ['strategies.blending.type="cfl_simplified"']),
    ("split_merge/merge_off", "split_merge", ["adaptivity.merge=false"]),
    ("split_merge/decide_every_step", "split_merge", ["adaptivity.decide_interval=1"]),
]
# Not registered yet (open issues): surface detector "screen_space", blending
# "orthmann_kolb_2012". The tool lists them as skipped so that the table says so.
PENDING = [("split_merge/screen_space", "surface detector screen_space (render issue)"),
           ("split_merge/orthmann_kolb_2012", "blending orthmann_kolb_2012 (its own issue)")]
SAMPLE_TIMES = [0.5, 0.75, 1.0]


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: float(v) for k, v in r.items()} for r in rows]


def at_time(rows, t, key):
    """Value of a column at the row closest to time t."""
    best = min(rows, key=lambda r: abs(r["time"] - t))
    return best.get(key, float("nan"))


def run(args, name, scene, sets):
    out = os.path.join(args.out, name.replace("/", "__"))
    cmd = [os.path.join(args.build, "apps", "spindrift"), "run", os.path.join("scenes", "paper", scene + ".toml"),
           "--backend", args.backend, "--out", out, "--progress", "none", "--end", str(args.end),
           "--set", "output.write_frames=false"]
    if args.scale:
        count = args.scale * (8 if scene == "high_res" else 1)
        cmd += ["--set", "resolution.target_count=%d" % count]
    for s in sets:
        cmd += ["--set", s]
    print("==", name, flush=True)
    t0 = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        print(p.stdout, p.stderr, file=sys.stderr)
        return {"name": name, "status": "failed (exit %d)" % p.returncode}
    wall = time.time() - t0
    summary = p.stdout.strip().splitlines()
    ms_step = float("nan")
    for line in summary:
        if "ms/step" in line:
            ms_step = float(line.split("ms/step")[0].split(",")[-1].strip().split()[0])
    stats = read_csv(os.path.join(out, "stats.csv"))
    probes = read_csv(os.path.join(out, "probes.csv"))
    last = stats[-1]
    rec = {
        "name": name, "status": "ok", "wall_s": last["wall_s"], "process_s": wall, "ms_per_step": ms_step,
        "steps": last["step"], "sim_s": last["time"],
        "final_level0": last["level0"], "final_level1": last["level1"],
        "peak_particles": max(r["particles"] for r in stats),
        "peak_level1": max(r["level1"] for r in stats),
        "splits": last["splits"], "merges": last["merges"],
        "mean_density_error": last["mean_density_error"],
        "_stats": stats, "_probes": probes,
    }
    return rec


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--out", default="ablation_out")
    ap.add_argument("--end", type=float, default=2.0)
    ap.add_argument("--scale", type=int, default=0)
    ap.add_argument("--only", default="")
    ap.add_argument("--plot-from", default="", help="only draw wall_vs_sim.png from a wall_vs_sim.csv")
    ap.add_argument("--label", default="", help="plot title suffix (card)")
    args = ap.parse_args()
    if args.plot_from:
        plot(args.plot_from, os.path.join(os.path.dirname(args.plot_from) or ".", "wall_vs_sim.png"),
             args.label or "from " + args.plot_from)
        return
    os.makedirs(args.out, exist_ok=True)
    only = set(filter(None, args.only.split(",")))
    recs = [run(args, n, sc, st) for (n, sc, st) in CONFIGS if not only or n in only or n == "high_res"]
    ref = next((r for r in recs if r["name"] == "high_res" and r["status"] == "ok"), None)
    for r in recs:
        if r["status"] != "ok" or ref is None:
            continue
        for t in SAMPLE_TIMES:
            if t > args.end + 1e-9:
                continue
            r["front_diff_%g" % t] = at_time(r["_probes"], t, "front") - at_time(ref["_probes"], t, "front")
            r["pillar_fx_diff_%g" % t] = (at_time(r["_probes"], t, "pillar_force_x")
                                          - at_time(ref["_probes"], t, "pillar_force_x"))
        r["speedup_vs_high_res"] = ref["wall_s"] / r["wall_s"] if r["wall_s"] > 0 else float("nan")
    for n, why in PENDING:
        recs.append({"name": n, "status": "skipped: not implemented yet, " + why})
    cols = ["name", "status", "wall_s", "process_s", "ms_per_step", "speedup_vs_high_res", "steps", "sim_s",
            "final_level0", "final_level1", "peak_particles", "peak_level1", "splits", "merges",
            "mean_density_error"]
    cols += ["front_diff_%g" % t for t in SAMPLE_TIMES] + ["pillar_fx_diff_%g" % t for t in SAMPLE_TIMES]
    path = os.path.join(args.out, "ablation.csv")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in recs:
            w.writerow([("%.6g" % r[c]) if isinstance(r.get(c), float) else r.get(c, "") for c in cols])
    print("wrote", path)
    # Long-format curves, so that the plot can also be drawn on another machine
    # (bench/ablation.py --plot-from wall_vs_sim.csv).
    curves = os.path.join(args.out, "wall_vs_sim.csv")
    with open(curves, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["name", "time", "wall_s"])
        for r in recs:
            for st in r.get("_stats", []):
                w.writerow([r["name"], "%.6g" % st["time"], "%.6g" % st["wall_s"]])
    plot(curves, os.path.join(args.out, "wall_vs_sim.png"), "backend " + args.backend)
    report(recs)


def plot(curves_csv, png, label):
    series = {}
    with open(curves_csv, newline="") as f:
        for row in csv.DictReader(f):
            series.setdefault(row["name"], ([], []))
            series[row["name"]][0].append(float(row["time"]))
            series[row["name"]][1].append(float(row["wall_s"]))
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for name, (t, w) in series.items():
            ax.plot(t, w, label=name)
        ax.set_xlabel("simulated time (s)")
        ax.set_ylabel("wall time (s)")
        ax.set_title("Wall time against simulated time (cf. Fig. 4), %s" % label)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(png, dpi=120)
        print("wrote", png)
    except ImportError:
        print("matplotlib is not installed: %s skipped (pip install matplotlib; then bench/ablation.py "
              "--plot-from %s)" % (png, curves_csv))


def report(recs):
    for r in recs:
        if r.get("status") == "ok":
            print("%-34s wall %7.2f s  %6.3f ms/step  low %6d high %6d  splits %5d merges %4d  speedup %.2f"
                  % (r["name"], r["wall_s"], r["ms_per_step"], r["final_level0"], r["final_level1"], r["splits"],
                     r["merges"], r.get("speedup_vs_high_res", float("nan"))))
        else:
            print("%-34s %s" % (r["name"], r["status"]))


if __name__ == "__main__":
    main()
