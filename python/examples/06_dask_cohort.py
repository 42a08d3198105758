"""Thumbnails of a folder of volumes on a dask cluster: one PNG per volume.

    python 06_dask_cohort.py FOLDER OUT [--workers 2] [--threads 1] [--size 256x256]
        [--preset bone] [--azimuth 30] [--elevation 10] [--scheduler ADDRESS]

Every entry of FOLDER that brickcast.load reads is a task (a file, or a
folder holding a DICOM series); header-data pairs (.mhd/.raw, .nhdr/.raw,
.hdr/.img) count once. Without --scheduler a LocalCluster of --workers
processes is started (this script must then be run as a script: worker
processes import it, hence the ``__main__`` guard). With --scheduler the
tasks go to that cluster; FOLDER and OUT must be visible to its workers.

What goes to the workers is small: the path, and a TransferFunction and a
Camera, which pickle. Each worker loads its volume from the path (a
Volume is never shipped through the scheduler) and renders it with one
Renderer per worker process of --threads threads, so workers × threads
should match the cores. A volume that fails to load or render is reported
with its error (OUT/report.json lists every task); the others still render.
The exit status is 1 when any task failed.
"""

import argparse
import functools
import json
import os
import sys
import time
from pathlib import Path

import brickcast

# Data files of a header-data pair: their header is the task.
DATA_SUFFIXES = {".raw", ".img", ".zraw"}


def inputs(folder):
    """The entries of ``folder`` to render, sorted: files and sub-folders, minus hidden
    entries and the data halves of header-data pairs."""
    out = []
    for p in sorted(Path(folder).iterdir()):
        if p.name.startswith(".") or (p.is_file() and p.suffix.lower() in DATA_SUFFIXES):
            continue
        out.append(p)
    return out


@functools.lru_cache(maxsize=None)
def worker_renderer(threads):
    """One Renderer per worker process (and thread count), made on first use there."""
    return brickcast.Renderer(threads=threads)


SUFFIXES = (".gz", ".nii", ".nrrd", ".nhdr", ".mha", ".mhd", ".vti", ".dcm", ".hdr", ".zarr", ".ome")


def png_names(paths):
    """OUT names: the input's name without its format suffixes (ct.nii.gz -> ct.png), or its
    whole name when two inputs would share that (ct.nrrd and ct.nhdr -> ct.nrrd.png, ...)."""
    def stem(p):
        name = Path(p).name
        while name.lower().endswith(SUFFIXES):
            name = name[: name.rfind(".")]
        return name or Path(p).name

    stems = [stem(p) for p in paths]
    return [f"{s if stems.count(s) == 1 else Path(p).name}.png" for p, s in zip(paths, stems)]


def render_one(path, png, tf, camera, size, threads):
    """Task: load ``path``, render it, write ``png``. Returns a report row; an error
    becomes the row's ``error`` instead of failing the task."""
    png = Path(png)
    row = {"input": str(path), "png": None, "error": None, "worker_pid": os.getpid()}
    t = time.perf_counter()
    try:
        volume = brickcast.load(path)
        image = worker_renderer(threads).render(volume, tf, camera, size=size)
        brickcast.save_png(png, image)
        row["png"] = str(png)
        row["dims"] = list(volume.dims)
    except Exception as e:  # reported per task, not fatal to the run
        row["error"] = f"{type(e).__name__}: {e}"
    row["seconds"] = round(time.perf_counter() - t, 3)
    return row


def render_folder(client, folder, out_dir, tf, camera, size, threads=1):
    """Submits one task per input and gathers the report rows, in input order."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [str(p) for p in inputs(folder)]
    pngs = [str(out_dir / n) for n in png_names(paths)]
    futures = client.map(render_one, paths, pngs, tf=tf, camera=camera, size=size, threads=threads, pure=False)
    return client.gather(futures)


def main(argv=None):
    from dask.distributed import Client, LocalCluster

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1, help="render threads per worker process")
    ap.add_argument("--size", default="256x256")
    ap.add_argument("--preset", default="bone")
    ap.add_argument("--azimuth", type=float, default=30.0)
    ap.add_argument("--elevation", type=float, default=10.0)
    ap.add_argument("--scheduler", help="address of a running dask scheduler")
    a = ap.parse_args(argv)
    w, _, h = a.size.partition("x")
    size = (int(w), int(h))
    tf = brickcast.TransferFunction.preset(a.preset)
    camera = brickcast.Camera(azimuth=a.azimuth, elevation=a.elevation)

    if a.scheduler:
        cluster, client = None, Client(a.scheduler)
    else:
        cluster = LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        t = time.perf_counter()
        rows = render_folder(client, a.folder, a.out, tf, camera, size, a.threads)
        elapsed = time.perf_counter() - t
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

    report = a.out / "report.json"
    tmp = report.with_name(report.name + ".tmp")
    tmp.write_text(json.dumps(rows, indent=1))
    os.replace(tmp, report)
    failed = [r for r in rows if r["error"]]
    for r in failed:
        print(f"failed: {r['input']}: {r['error']}", file=sys.stderr)
    print(f"{len(rows) - len(failed)} of {len(rows)} rendered in {elapsed:.1f} s; report: {report}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
