"""Preset mode of bench/compare_vtk.py (`--volume`): presets on real CT, brickcast against VTK.

For each volume (a NRRD file or a DICOM folder) and each preset (default: all
of 3D Slicer's, from `brickcast presets --json`), renders one image with
`brickcast render --preset NAME` and one with VTK's
vtkFixedPointVolumeRayCastMapper fed the same preset values (colour, scalar
opacity, gradient opacity, unit distance, shade flag, ambient / diffuse /
specular / specular power), the same view (orthographic, anterior with
--elevation, framed on the bounding sphere), image size, sample distance,
early ray termination (VTK's) and no jitter, and reports SSIM and PSNR on luma.
Image quality only: nothing is timed.

Same geometry: VTK gets the voxels as a numpy array made here (NRRD: this
script's reader, axes with a backward space direction flipped so that VTK's
axis-aligned image covers the same world box; DICOM: pydicom, slices sorted
along the normal, rescale applied). Before rendering, the world bounding box,
spacing and value range are checked against `brickcast info --json`, so both
renderers see the same volume at the same place. Integer volumes whose values
fit int16 are given to VTK as int16 (lossless), VTK's usual CT type.

Writes bench/results/slicer_presets_vtk.{json,md}, one pair sheet per volume
(docs/images/slicer-presets-vtk-<volume>.png: brickcast left, VTK right) and
keeps the single frames in bench/out/slicer-presets-vtk/ (git-ignored).
"""
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import compare_vtk as cv

ROOT = cv.ROOT


def brickcast_json(binary, *args):
    r = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"compare_vtk: brickcast {' '.join(map(str, args))} failed: {r.stderr.strip()}")
    return json.loads(r.stdout)


def pick_presets(binary, spec):
    listed = {p["name"]: p for p in brickcast_json(binary, "presets", "--json")}
    if spec == "slicer":
        names = [n for n, p in listed.items() if p.get("origin") == "slicer"]
    else:
        names = [n.strip() for n in spec.split(",") if n.strip()]
    unknown = [n for n in names if n not in listed]
    if unknown or not names:
        sys.exit(f"compare_vtk: unknown preset(s) {', '.join(unknown) or spec} (brickcast presets lists them)")
    return [listed[n] for n in names]


def load_nrrd(path):
    import numpy as np
    arr, hdr = cv.read_nrrd_for_vtk(path, allow_flips=True)
    nx, ny, nz = hdr["sizes"]
    vol = arr.reshape(nz, ny, nx)
    origin = list(hdr["origin"])
    for a, flipped in enumerate(hdr["flips"]):
        if flipped:  # world = origin - i * spacing: index the other way round
            vol = np.flip(vol, axis=2 - a)
            origin[a] -= (hdr["sizes"][a] - 1) * hdr["spacing"][a]
    return np.ascontiguousarray(vol), {"sizes": hdr["sizes"], "spacing": hdr["spacing"], "origin": origin}


def load_dicom(folder):
    """An axis-aligned single-series DICOM folder, as (z, y, x) array of the rescaled values."""
    import numpy as np
    import pydicom
    slices = []
    for p in sorted(Path(folder).iterdir()):
        if p.is_file() and not p.name.startswith("."):
            try:
                d = pydicom.dcmread(p)
            except pydicom.errors.InvalidDicomError:
                continue  # not DICOM (brickcast skips these too, with a note)
            if "PixelData" in d:
                slices.append(d)
    if not slices or len({d.get("SeriesInstanceUID") for d in slices}) != 1:
        sys.exit(f"compare_vtk: {folder}: need exactly one DICOM series with pixel data")
    iop = [float(x) for x in slices[0].ImageOrientationPatient]
    if any(abs(a - b) > 1e-4 for a, b in zip(iop, [1, 0, 0, 0, 1, 0])):
        sys.exit(f"compare_vtk: {folder}: only axial series with orientation 1,0,0,0,1,0 are supported here ({iop})")
    slices.sort(key=lambda d: float(d.ImagePositionPatient[2]))
    z = [float(d.ImagePositionPatient[2]) for d in slices]
    steps = np.diff(z)
    if len(z) < 2 or steps.min() <= 0 or steps.max() - steps.min() > 1e-3:
        sys.exit(f"compare_vtk: {folder}: slices are not evenly spaced ({steps.min()}..{steps.max()} mm)")
    vol = np.stack([d.pixel_array.astype(np.float64) * float(d.get("RescaleSlope", 1)) + float(d.get("RescaleIntercept", 0))
                    for d in slices])
    if np.all(vol == np.round(vol)):
        vol = vol.astype(np.int32)
    psy, psx = (float(x) for x in slices[0].PixelSpacing)  # row spacing (y), column spacing (x)
    nz, ny, nx = vol.shape
    return vol, {"sizes": [nx, ny, nz], "spacing": [psx, psy, float(np.mean(steps))],
                 "origin": [float(x) for x in slices[0].ImagePositionPatient]}


def world_box(dims, spacing, origin, direction):
    """Min and max world corner of the voxel centres."""
    import numpy as np
    d = np.asarray(direction, dtype=float).reshape(3, 3) * np.asarray(spacing, dtype=float)
    corners = [np.asarray(origin) + d @ np.array([i, j, k]) * 1.0
               for i in (0, dims[0] - 1) for j in (0, dims[1] - 1) for k in (0, dims[2] - 1)]
    return np.min(corners, axis=0), np.max(corners, axis=0)


def check_against_brickcast(binary, path, vol, geom):
    """The volume VTK gets covers brickcast's world box with its spacing and value range."""
    import numpy as np
    info = brickcast_json(binary, "info", path, "--json")
    lo_b, hi_b = world_box(info["dims"], info["spacing"], info["origin"], info["direction"])
    lo_v, hi_v = world_box(geom["sizes"], geom["spacing"], geom["origin"], np.eye(3).ravel())
    d = np.abs(np.asarray(info["direction"]).reshape(3, 3))
    spacing_world = d @ np.asarray(info["spacing"])  # axis-aligned: each world axis's spacing
    problems = []
    if not np.allclose(lo_b, lo_v, atol=1e-3) or not np.allclose(hi_b, hi_v, atol=1e-3):
        problems.append(f"world box brickcast {lo_b}..{hi_b}, here {lo_v}..{hi_v}")
    if not np.allclose(spacing_world, geom["spacing"], atol=1e-4):
        problems.append(f"spacing brickcast {spacing_world}, here {geom['spacing']}")
    if not np.allclose(info["value_range"], [float(vol.min()), float(vol.max())], atol=1e-3):
        problems.append(f"value range brickcast {info['value_range']}, here {[vol.min(), vol.max()]}")
    if problems:
        sys.exit(f"compare_vtk: {path}: the volume for VTK differs from brickcast's: " + "; ".join(problems))
    return info


def prepare_volume(binary, path, work):
    """Loads `path` for VTK, checks it against brickcast, saves it as .npy; returns the case header."""
    import numpy as np
    p = Path(path)
    if not p.exists():
        sys.exit(f"compare_vtk: {p}: no such file or folder (sample data: scripts/fetch-sample-data.sh)")
    try:
        vol, geom = load_dicom(p) if p.is_dir() else load_nrrd(p)
    except (OSError, ValueError, KeyError, AttributeError) as e:
        sys.exit(f"compare_vtk: {p}: cannot read it for VTK: {e}")
    info = check_against_brickcast(binary, p, vol, geom)
    if vol.dtype.kind in "iu" and vol.min() >= -32768 and vol.max() <= 32767:
        vol = vol.astype(np.int16)
    npy = work / f"{p.stem.split('.')[0]}.npy"
    np.save(npy, vol)
    name = p.name.split(".")[0]
    return {"name": name, "input": cv.rel(p), "path": str(p.resolve()), "npy": str(npy), "geometry": geom, "vtk_dtype": str(vol.dtype),
            "brickcast_info": {k: info[k] for k in ("format", "dims", "spacing", "origin", "direction", "dtype", "value_range")}}


def render_pair(binary, a, vol, preset, frames, work):
    """One brickcast and one VTK image of `preset` on `vol`; returns the case record."""
    tf = preset["tf"]
    name = preset["name"]
    sd = a.sample_distance_voxels * min(vol["geometry"]["spacing"])
    shading = True if tf.get("shading") is None else bool(tf["shading"])
    lighting = tf.get("lighting") or {"ambient": 0.25, "diffuse": 0.75, "specular": 0.3, "specular_power": 24.0}
    bc_png, vtk_png, win_png = (frames / f"{k}_{name}.png" for k in ("brickcast", "vtk", "vtk_window"))
    cv.run_child([binary, "render", vol["path"], "--preset", name, "--size", f"{a.size}x{a.size}", "--projection", "ortho",
                  "--sample-distance", repr(sd), "--jitter", "off", "--ert", cv.VTK_ERT, "--threads", a.threads,
                  "--smt", 1, "--elevation", a.elevation, "-o", bc_png])
    spec = {"npy": vol["npy"], "geometry": vol["geometry"], "tf": tf, "size": a.size, "sample_distance_mm": sd,
            "shading": shading, "lighting": lighting, "threads": a.threads, "frames": 0, "azimuth": 0.0,
            "elevation": a.elevation, "image": str(vtk_png), "window_image": str(win_png)}
    sp = work / f"spec-{vol['name']}-{name}.json"
    sp.write_text(json.dumps(spec))
    out, _, _ = cv.run_child([sys.executable, Path(cv.__file__).resolve(), "--vtk-child", sp], env=cv.child_env())
    child = json.loads(out.strip().splitlines()[-1])
    sim = cv.similarity(bc_png, vtk_png)
    cv.log(f"  {vol['name']} {name}: SSIM {sim['ssim_luma']:.3f} (object {sim.get('ssim_luma_object', float('nan')):.3f}), "
           f"PSNR {sim['psnr_luma_db']:.1f} dB")
    return {"preset": name, "shading": shading, "lighting": lighting, "sample_distance_mm": sd,
            "images": {"brickcast": cv.rel(bc_png), "vtk": cv.rel(vtk_png), "vtk_window": cv.rel(win_png)},
            "similarity": sim, "window_similarity": cv.similarity(bc_png, win_png),
            "vtk_version": child["vtk_version"], "window": child["window"]}


def lscpu_model():
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    except OSError:
        return None
    return next((l.split(":", 1)[1].strip() for l in out.splitlines() if l.startswith("Model name")), None)


def main(a):
    binary = Path(os.environ.get("BRICKCAST", ROOT / "target" / "release" / "brickcast")).resolve()
    if not binary.exists():
        sys.exit(f"compare_vtk: no brickcast binary at {binary}: build it or set BRICKCAST")
    window = cv.check_offscreen(a.no_install)
    results_dir = Path(a.out).resolve() if a.out else ROOT / "bench" / "results"
    images_dir = Path(a.out).resolve() if a.out else ROOT / "docs" / "images"
    frames_root = (Path(a.out).resolve() if a.out else ROOT / "bench" / "out") / "slicer-presets-vtk"
    for d in (results_dir, images_dir, frames_root):
        d.mkdir(parents=True, exist_ok=True)
    presets = pick_presets(binary, a.presets)
    work = Path(tempfile.mkdtemp(prefix="vtk-presets-"))
    t0 = time.perf_counter()
    volumes = []
    for path in a.volume:
        vol = prepare_volume(binary, path, work)
        cv.log(f"\n=== {vol['name']}: {vol['geometry']['sizes']} at {vol['geometry']['spacing']} mm")
        frames = frames_root / vol["name"]
        frames.mkdir(exist_ok=True)
        vol["cases"] = [render_pair(binary, a, vol, p, frames, work) for p in presets]
        volumes.append(vol)
    version = subprocess.run([str(binary), "--version"], capture_output=True, text=True).stdout.strip()
    meta = {"command": "python3 bench/compare_vtk.py " + " ".join(sys.argv[1:]), "date": time.strftime("%Y-%m-%d %H:%M"),
            "machine": cv.machine(), "cpu": lscpu_model(), "vtk_pins": cv.PINS, "offscreen_window": window,
            "vtk_version": volumes[0]["cases"][0]["vtk_version"] if volumes and volumes[0]["cases"] else None,
            "brickcast": {"binary": str(binary), "version": version, **cv.git_info(),
                          "binary_mtime": time.strftime("%Y-%m-%d %H:%M", time.localtime(binary.stat().st_mtime))},
            "size": a.size, "elevation": a.elevation, "sample_distance_voxels": a.sample_distance_voxels,
            "ert": cv.VTK_ERT, "jitter": "off", "threads": a.threads, "minutes": (time.perf_counter() - t0) / 60}
    for v in volumes:
        del v["npy"], v["path"]
    (results_dir / "slicer_presets_vtk.json").write_text(json.dumps({"meta": meta, "volumes": volumes}, indent=1))
    write_markdown(results_dir / "slicer_presets_vtk.md", meta, volumes)
    for v in volumes:
        pair_sheet(v, images_dir / f"slicer-presets-vtk-{v['name'].lower()}.png", a.size // 2)
    cv.shutil.rmtree(work, ignore_errors=True)


def write_markdown(path, meta, volumes):
    names = [c["preset"] for c in volumes[0]["cases"]] if volumes else []
    header = ["preset", "shade"] + [f"{v['name']} SSIM (image / object)" for v in volumes] + \
             [f"{v['name']} PSNR dB" for v in volumes] + [f"{v['name']} mean luma bc / VTK" for v in volumes]
    lines = [f"<!-- {meta['command']} — {meta['machine']} — {meta['date']} -->",
             f"{meta['size']}×{meta['size']}, orthographic, anterior view at elevation {meta['elevation']:g}°, sample distance "
             f"{meta['sample_distance_voxels']} × the smallest spacing, early ray termination at {meta['ert']} (VTK's), no "
             f"jitter, each preset's own shading and lighting in both renderers; VTK {meta['vtk_version']} "
             f"vtkFixedPointVolumeRayCastMapper ({meta['offscreen_window']}); {meta['brickcast']['version']} at "
             f"{meta['brickcast']['commit']}. SSIM (11×11 Gaussian window) and PSNR on luma (Rec. 709) against the mapper's "
             "own ray-cast image; 'object' = the box around what either renderer drew; mean luma over that foreground.",
             "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for i, n in enumerate(names):
        cs = [v["cases"][i] for v in volumes]
        row = [n, "on" if cs[0]["shading"] else "off"]
        row += [f"{c['similarity']['ssim_luma']:.3f} / {c['similarity'].get('ssim_luma_object', float('nan')):.3f}" for c in cs]
        row += [f"{c['similarity']['psnr_luma_db']:.1f}" for c in cs]
        row += [f"{c['similarity'].get('mean_luma_foreground', {}).get('brickcast', float('nan')):.0f} / "
                f"{c['similarity'].get('mean_luma_foreground', {}).get('vtk', float('nan')):.0f}" for c in cs]
        lines.append("| " + " | ".join(row) + " |")
    for v in volumes:
        s = sorted(c["similarity"]["ssim_luma"] for c in v["cases"])
        lines.append(f"\n{v['name']}: median SSIM {cv.median(s):.3f}, range {s[0]:.3f}–{s[-1]:.3f}; "
                     f"{v['geometry']['sizes']} voxels at {', '.join(f'{x:.4g}' for x in v['geometry']['spacing'])} mm.")
    path.write_text("\n".join(lines) + "\n")
    print(path.read_text())


def pair_sheet(vol, out_png, tile):
    """brickcast | VTK pairs, five per row, each labelled with the preset and its SSIM."""
    from PIL import Image, ImageDraw, ImageFont
    cases, cols, pad, gap, label_h = vol["cases"], 5, 8, 2, 16
    font = ImageFont.load_default(size=11)
    rows = (len(cases) + cols - 1) // cols
    w, h = cols * (2 * tile + gap + pad) + pad, 22 + rows * (tile + label_h + pad)
    im = Image.new("RGB", (w, h), (24, 24, 24))
    d = ImageDraw.Draw(im)
    d.text((pad, 4), f"{vol['name']}: brickcast (left) and VTK vtkFixedPointVolumeRayCastMapper (right), same preset values",
           fill=(235, 235, 235), font=ImageFont.load_default(size=13))
    for i, c in enumerate(cases):
        x, y = pad + (i % cols) * (2 * tile + gap + pad), 22 + (i // cols) * (tile + label_h + pad)
        for k, key in enumerate(("brickcast", "vtk")):
            im.paste(Image.open(ROOT / c["images"][key]).convert("RGB").resize((tile, tile)), (x + k * (tile + gap), y))
        text = f"{c['preset']}  SSIM {c['similarity']['ssim_luma']:.2f}"
        d.text((x + (2 * tile + gap - d.textlength(text, font=font)) / 2, y + tile + 2), text, fill=(235, 235, 235), font=font)
    tmp = out_png.with_suffix(".png.tmp")
    im.save(tmp, format="PNG", optimize=True)
    os.replace(tmp, out_png)
