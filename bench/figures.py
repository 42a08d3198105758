#!/usr/bin/env python3
"""Reproduce the paper's Figures 4-7 (and more) with `brickcast bench`.

Runs `brickcast bench --json` for each configuration, one after the other in
one session (so ratios are measured side by side), writes every result to
bench/results/<figure>.json, a markdown table to bench/results/<figure>.md,
and a chart to docs/images/<figure>.png (matplotlib, installed into
bench/.venv by this script when missing).

Usage: python3 bench/figures.py [fig4 fig5 fig6 fig7 accel tfchange isa]...
Environment: BRICKCAST (binary, default target/release/brickcast),
FRAMES (frames per configuration, default per figure).
"""
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
IMAGES = ROOT / "docs" / "images"
DATA = ROOT / "data"
BIN = Path(os.environ.get("BRICKCAST", ROOT / "target" / "release" / "brickcast"))


def sh(args, **kw):
    print("+", " ".join(map(str, args)), flush=True)
    return subprocess.run(list(map(str, args)), check=True, **kw)


def phantom(dims):
    path = DATA / f"phantom-{dims[0]}x{dims[1]}x{dims[2]}.nrrd"
    if not path.exists():
        DATA.mkdir(exist_ok=True)
        sh([BIN, "phantom", "-o", path, "--size", ",".join(map(str, dims))])
    return path


def bench(inp, *flags, frames=6):
    out = sh([BIN, "bench", inp, "--json", "--frames", frames, *flags], capture_output=True, text=True)
    j = json.loads(out.stdout)
    j["flags"] = " ".join(map(str, flags))
    print(f"  median {j['median_ms']:.1f} ms  ({j['fps']:.2f} fps, {j['samples_per_s'] / 1e6:.1f} M samples/s)", flush=True)
    return j


def machine():
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}"


def save(name, rows, header, table, note):
    RESULTS.mkdir(parents=True, exist_ok=True)
    meta = {"machine": machine(), "date": time.strftime("%Y-%m-%d"), "command": f"python3 bench/figures.py {name}"}
    (RESULTS / f"{name}.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    lines = [f"<!-- {name}: {meta['command']} — {meta['machine']} — {meta['date']} -->", note, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in table]
    (RESULTS / f"{name}.md").write_text("\n".join(lines) + "\n")
    print((RESULTS / f"{name}.md").read_text())


def plt():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as p

        return p
    except ImportError:
        venv = ROOT / "bench" / ".venv"
        if not (venv / "bin" / "python").exists():
            sh([sys.executable, "-m", "venv", venv])
            sh([venv / "bin" / "pip", "install", "-q", "matplotlib==3.9.2"])
        os.execv(str(venv / "bin" / "python"), [str(venv / "bin" / "python"), *sys.argv])


def fig4():
    """Block-wise speedup over ray-by-ray on the linear layout, per brick size."""
    inp = phantom([512, 512, 512])
    # Elevation 30°: the orbit's rays cross all three axes (a level orbit
    # marches along x/y rows, which the linear layout caches well anyway).
    common = ["--preset", "soft-tissue", "--accel", "none", "--ert", "1", "--shading", "off", "--elevation", "30"]
    f = int(os.environ.get("FRAMES", 3))
    base = bench(inp, *common, "--layout", "linear", "--traversal", "ray", frames=f)
    rows, table = [base], [["linear, ray by ray", "-", f"{base['median_ms']:.0f}", "1.00"]]
    for b in [8, 16, 32, 64, 128, 256, 512]:
        r = bench(inp, *common, "--brick", b, "--traversal", "block", frames=f)
        rows.append(r)
        kib = b**3 * 2 // 1024
        table.append([f"{b}³ block-wise", f"{kib} KiB", f"{r['median_ms']:.0f}", f"{base['median_ms'] / r['median_ms']:.2f}"])
    save("fig4", rows, ["layout / traversal", "brick", "ms/frame", "speedup"], table,
         "512³ phantom, 512×512, soft-tissue, no skipping, no ERT, shading off, orbit at elevation 30°, 2 threads.")
    p = plt()
    xs = [t[0].split()[0] for t in table[1:]]
    p.figure(figsize=(6, 3.5))
    p.bar(xs, [float(t[3]) for t in table[1:]], color="#c8a15a")
    p.axhline(1.0, color="k", lw=0.8)
    p.ylabel("speedup over linear ray-by-ray")
    p.xlabel("brick size (block-wise traversal)")
    p.title("Figure 4 reproduced: block-wise raycasting speedup")
    p.tight_layout()
    IMAGES.mkdir(parents=True, exist_ok=True)
    p.savefig(IMAGES / "fig4.png", dpi=110)


def fig5():
    """SMP and SMT: 1 and 2 cores, SMT forced to 2 lanes per core."""
    inp = phantom([512, 512, 512])
    common = ["--preset", "soft-tissue", "--accel", "none", "--ert", "1", "--shading", "off", "--elevation", "30"]
    f = int(os.environ.get("FRAMES", 3))
    rows, table = [], []
    configs = [(1, 1), (1, 2), (2, 1), (2, 2)]
    for t, s in configs:
        rows.append(bench(inp, *common, "--threads", t, "--smt", s, frames=f))
    one = rows[0]["median_ms"]
    for (t, s), r in zip(configs, rows):
        label = f"{t} core{'s' if t > 1 else ''} × {s} lane{'s' if s > 1 else ''}"
        if s > 1:
            label += " (SMT forced; this CPU has no SMT)"
        table.append([label, t * s, f"{r['median_ms']:.0f}", f"{one / r['median_ms']:.2f}"])
    save("fig5", rows, ["configuration", "threads", "ms/frame", "speedup"], table,
         "512³ phantom, 512×512, soft-tissue, no skipping, no ERT, shading off, orbit at elevation 30°, 32³ bricks.")
    p = plt()
    p.figure(figsize=(6, 3.5))
    p.bar([t[0].split(" (")[0] for t in table], [float(t[3]) for t in table], color="#5a8ac8")
    p.ylabel("speedup over 1 thread")
    p.title("Figure 5 reproduced: SMP and (forced) SMT")
    p.tight_layout()
    p.savefig(IMAGES / "fig5.png", dpi=110)


def fig6():
    """Gradient caching none / cell / block over sample distances and zooms."""
    inp = phantom([256, 256, 256])  # 1 mm voxels: sample distances in mm are in voxels
    f = int(os.environ.get("FRAMES", 2))
    common = ["--preset", "soft-tissue", "--accel", "none", "--ert", "1", "--size", "384x384"]
    rows, table = [], []
    for zoom in [0.5, 1.0, 2.0]:
        for sd in [1.0, 0.5, 0.25, 0.125]:
            line = [zoom, sd]
            for gc in ["none", "cell", "block"]:
                r = bench(inp, *common, "--zoom", zoom, "--sample-distance", sd, "--gradient-cache", gc, frames=f)
                r["zoom"], r["sd"], r["gc"] = zoom, sd, gc
                rows.append(r)
                line.append(f"{r['median_ms']:.0f}")
            line.append(f"{float(line[2]) / float(line[4]):.2f}")
            table.append(line)
    save("fig6", rows, ["zoom", "sample distance (voxels)", "none ms", "cell ms", "block ms", "none/block"], table,
         "256³ phantom (1 mm voxels), 384×384, soft-tissue, no skipping, no ERT, shading on (central differences), 2 threads.")
    p = plt()
    fig, axes = p.subplots(1, 3, figsize=(11, 3.4), sharey=False)
    for ax, zoom in zip(axes, [0.5, 1.0, 2.0]):
        for gc, c in [("none", "#888"), ("cell", "#5a8ac8"), ("block", "#c8a15a")]:
            pts = [(r["sd"], r["median_ms"]) for r in rows if r["zoom"] == zoom and r["gc"] == gc]
            ax.plot([x for x, _ in pts], [y for _, y in pts], "o-", color=c, label=gc)
        ax.set_xscale("log", base=2)
        ax.invert_xaxis()
        ax.set_title(f"zoom {zoom}")
        ax.set_xlabel("sample distance (voxels)")
    axes[0].set_ylabel("ms / frame")
    axes[0].legend()
    fig.suptitle("Figure 6 reproduced: gradient caching")
    fig.tight_layout()
    fig.savefig(IMAGES / "fig6.png", dpi=110)


def fig7():
    """Entry points at block / octree granularity, plus the invisibility cache, on a large volume."""
    inp = phantom([512, 512, 1024])
    f = int(os.environ.get("FRAMES", 6))
    configs = [
        # The scalar kernel: the invisibility cache is the scalar kernel's (the SIMD kernels leave it out).
        ("block entry points", ["--isa", "scalar", "--accel", "none", "--skip-blocks", "on", "--entry-points", "on", "--gradient-cache", "block"]),
        ("octree entry points", ["--isa", "scalar", "--accel", "none", "--skip-blocks", "on", "--skip-octree", "on", "--entry-points", "on", "--gradient-cache", "block"]),
        ("octree + invisibility cache", ["--isa", "scalar", "--accel", "all"]),
    ]
    rows, table = [], []
    for preset in ["bone", "skin"]:
        line = [preset]
        for name, flags in configs:
            r = bench(inp, "--preset", preset, *flags, frames=f)
            r["preset"], r["config"] = preset, name
            rows.append(r)
            line.append(f"{r['median_ms']:.0f} ({r['fps']:.1f} fps)")
        table.append(line)
    save("fig7", rows, ["preset", *[c[0] for c in configs]], table,
         "512×512×1024 phantom (0.5 × 0.5 × 0.25 mm), 512×512, orbit, 2 threads, shading on, scalar kernel.")
    p = plt()
    p.figure(figsize=(7, 3.5))
    import numpy as np

    x = np.arange(len(configs))
    for i, (preset, c) in enumerate([("bone", "#c8a15a"), ("skin", "#d08a7a")]):
        ys = [r["median_ms"] for r in rows if r["preset"] == preset]
        p.bar(x + (i - 0.5) * 0.38, ys, 0.38, label=preset, color=c)
    p.xticks(x, [c[0] for c in configs])
    p.ylabel("ms / frame")
    p.legend()
    p.title("Figure 7 reproduced: 512×512×1024")
    p.tight_layout()
    p.savefig(IMAGES / "fig7.png", dpi=110)


def accel():
    """--accel all vs none for bone on the 512³ phantom, side by side."""
    inp = phantom([512, 512, 512])
    f = int(os.environ.get("FRAMES", 6))
    rows = [bench(inp, "--preset", p, "--accel", a, frames=f) for p in ["bone", "soft-tissue"] for a in ["none", "all"]]
    table = []
    for i in range(0, 4, 2):
        n, a = rows[i], rows[i + 1]
        table.append([n["settings"]["preset"], f"{n['median_ms']:.0f}", f"{a['median_ms']:.0f} ({a['fps']:.1f} fps)", f"{n['median_ms'] / a['median_ms']:.1f}×", f"{a['peak_rss_mib']:.0f}"])
    save("accel", rows, ["preset", "--accel none ms", "--accel all ms", "speedup", "peak RSS MiB"], table,
         "512³ phantom (256 MiB of samples), 512×512, 2 threads, shading on, ERT 0.99.")


def tfchange():
    """Frame time right after a transfer-function change vs an unchanged one."""
    inp = phantom([512, 512, 512])
    r = bench(inp, "--preset", "bone", "--tf-change", frames=int(os.environ.get("FRAMES", 10)))
    t = r["tf_change"]
    save("tfchange", [r], ["frames with a new transfer function", "frames with the same"], [[f"{t['changed_median_ms']:.0f} ms", f"{t['unchanged_median_ms']:.0f} ms"]],
         "512³ phantom, bone, --accel all, 512×512; every other frame gets a new transfer function (reclassification of all octree nodes, invisibility cache cleared).")


def isa():
    """Every kernel level side by side (`bench --compare-isa`), with the bare fetch loop as the floor."""
    f = int(os.environ.get("FRAMES", 24))
    cases = [([512, 512, 512], "bone"), ([512, 512, 512], "soft-tissue"), ([512, 512, 1024], "bone")]
    rows, table = [], []
    for dims, preset in cases:
        out = sh([BIN, "bench", phantom(dims), "--json", "--frames", f, "--preset", preset, "--compare-isa"], capture_output=True, text=True)
        j = json.loads(out.stdout)
        case = f"{dims[0]}×{dims[1]}×{dims[2]} {preset}"
        for r in j["isa_compare"]:
            r["case"] = case
            rows.append(r)
            table.append([case, r["isa"], r["lanes"], f"{r['median_ms']:.1f}", f"{r['fps']:.1f}", f"{r['speedup_vs_scalar']:.2f}×",
                          f"{r['samples_per_s_per_core'] / 1e6:.1f}", f"{r['fetch_loop_samples_per_s_per_core'] / 1e6:.0f}", f"{r['pipeline_cost_in_fetches']:.1f}"])
        print(f"  images identical across levels: {j['images_identical']}", flush=True)
    save("isa", rows, ["case", "level", "lanes", "ms/frame", "fps", "vs scalar", "pipeline Msamples/s/core", "bare fetch Msamples/s/core", "cost per sample (fetches)"], table,
         f"512×512 image, sample distance 0.5 voxel, shading on, orthographic, orbit of {f} frames (levels interleaved frame by frame), 2 threads, --accel all. "
         "Samples are the ones resampled and classified (skipped ones not counted); the bare fetch loop marches every sample of the same rays "
         "(position, cell, addressing, 8 voxel gathers, trilinear) and nothing else.")
    p = plt()
    import numpy as np

    levels = sorted({r["isa"] for r in rows}, key=["scalar", "portable", "avx2", "avx512"].index)
    names = [f"{d[0]}×{d[1]}×{d[2]}\n{pr}" for d, pr in cases]
    x = np.arange(len(cases))
    p.figure(figsize=(7.5, 3.6))
    w = 0.8 / len(levels)
    for i, lv in enumerate(levels):
        ys = [next(r["fps"] for r in rows if r["isa"] == lv and r["case"].endswith(pr) and r["case"].startswith(f"{d[0]}×{d[1]}×{d[2]}")) for d, pr in cases]
        p.bar(x + (i - (len(levels) - 1) / 2) * w, ys, w, label=lv)
    p.xticks(x, names)
    p.ylabel("frames / s")
    p.legend()
    p.title("Kernel levels (same images)")
    p.tight_layout()
    p.savefig(IMAGES / "isa.png", dpi=110)


if __name__ == "__main__":
    plt()  # re-executes in bench/.venv first if matplotlib is missing
    todo = sys.argv[1:] or ["accel", "tfchange", "isa", "fig4", "fig5", "fig7", "fig6"]
    for name in todo:
        globals()[name]()
