#!/usr/bin/env python3
"""Contact sheets of 3D Slicer's volume-rendering presets in brickcast.

Renders every preset whose origin is "slicer" in `brickcast presets --json`
on each sample volume with `brickcast render` (one fixed view: anterior with a
little elevation, orthographic, the default sample distance, the preset's own
shading and lighting) and tiles the images into one PNG per volume with each
preset's name under its tile:

  docs/images/slicer-presets-lidc.png      LIDC-IDRI-0001 (DICOM series)
  docs/images/slicer-presets-ctchest4.png  CTChest4.nrrd (slicerio)

The single renders stay in bench/out/preset-sheet/<volume>/ (git-ignored).
Pillow (pinned) is installed into bench/.venv-sheet on first use; the script
then re-runs itself there. Sample data: scripts/fetch-sample-data.sh.

Usage:
  python3 bench/preset_sheet.py                     # both volumes, 224 px tiles
  python3 bench/preset_sheet.py --volume ctchest4 --tile 192
Environment: BRICKCAST (binary, default target/release/brickcast).
"""
import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
VENV = ROOT / "bench" / ".venv-sheet"
PINS = ["pillow==13.0.0"]
# name -> (input, output image, title)
VOLUMES = {
    "lidc": (DATA / "lidc-idri-0001", "slicer-presets-lidc.png", "LIDC-IDRI-0001 chest CT (TCIA, CC BY 3.0)"),
    "ctchest4": (DATA / "CTChest4.nrrd", "slicer-presets-ctchest4.png", "CTChest4 (slicerio sample data)"),
}


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def parse_args(argv):
    p = argparse.ArgumentParser(description="Render every 3D Slicer preset with brickcast and tile the images "
                                "into a contact sheet per volume (docs/images/slicer-presets-<volume>.png).")
    p.add_argument("--volume", action="append", choices=sorted(VOLUMES),
                   help="which sample volume (repeatable; default: all)")
    p.add_argument("--tile", type=int, default=224, help="tile width = height in pixels (default 224)")
    p.add_argument("--cols", type=int, default=5, help="tiles per row (default 5)")
    p.add_argument("--elevation", type=float, default=15.0,
                   help="view elevation in degrees above the anterior view (default 15)")
    p.add_argument("--out", metavar="DIR", help="write the sheets to DIR (default docs/images)")
    a = p.parse_args(argv)
    if not 32 <= a.tile <= 1024 or not 1 <= a.cols <= 20:
        p.error("--tile must be in [32, 1024] and --cols in [1, 20]")
    a.volume = a.volume or sorted(VOLUMES, reverse=True)
    return a


def ensure_venv_and_reexec():
    py = VENV / "bin" / "python"
    stamp = VENV / ".pins"
    if not (py.exists() and stamp.exists() and stamp.read_text() == "\n".join(PINS)):
        if not py.exists():
            subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", *PINS], check=True)
        stamp.write_text("\n".join(PINS))
    os.execv(str(py), [str(py), str(Path(__file__).resolve()), *sys.argv[1:]])


def slicer_presets(binary):
    out = subprocess.run([str(binary), "presets", "--json"], capture_output=True, text=True, check=True).stdout
    names = [p["name"] for p in json.loads(out) if p.get("origin") == "slicer"]
    if not names:
        sys.exit(f"preset_sheet: {binary} lists no Slicer presets (too old a build?)")
    return names


def render(binary, inp, preset, size, elevation, png):
    args = [str(binary), "render", str(inp), "--preset", preset, "--size", f"{size}x{size}",
            "--projection", "ortho", "--elevation", repr(elevation), "-o", str(png)]
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"preset_sheet: {' '.join(args)} failed:\n{r.stderr.strip()}")


def sheet(tiles, names, title, cols, tile, out_png):
    """Tiles the images into rows of `cols`, each with its name underneath."""
    from PIL import Image, ImageDraw, ImageFont
    font = ImageFont.load_default(size=max(10, tile // 16))
    big = ImageFont.load_default(size=max(12, tile // 12))
    label_h, title_h, pad = tile // 9 + 4, tile // 7 + 8, 4
    rows = (len(tiles) + cols - 1) // cols
    w = cols * (tile + pad) + pad
    h = title_h + rows * (tile + label_h + pad) + pad
    im = Image.new("RGB", (w, h), (24, 24, 24))
    d = ImageDraw.Draw(im)
    d.text((pad + 2, 4), title, fill=(235, 235, 235), font=big)
    for i, (path, name) in enumerate(zip(tiles, names)):
        x = pad + (i % cols) * (tile + pad)
        y = title_h + (i // cols) * (tile + label_h + pad)
        im.paste(Image.open(path).convert("RGB").resize((tile, tile)), (x, y))
        tw = d.textlength(name, font=font)
        d.text((x + (tile - tw) / 2, y + tile + 2), name, fill=(235, 235, 235), font=font)
    tmp = out_png.with_suffix(".png.tmp")
    im.save(tmp, format="PNG", optimize=True)
    os.replace(tmp, out_png)


def main(a):
    binary = Path(os.environ.get("BRICKCAST", ROOT / "target" / "release" / "brickcast")).resolve()
    if not binary.exists():
        sys.exit(f"preset_sheet: no brickcast binary at {binary}: build it (cargo build --release -p brickcast-cli) "
                 "or set BRICKCAST")
    names = slicer_presets(binary)
    out_dir = Path(a.out).resolve() if a.out else ROOT / "docs" / "images"
    out_dir.mkdir(parents=True, exist_ok=True)
    for key in a.volume:
        inp, out_name, title = VOLUMES[key]
        if not inp.exists():
            sys.exit(f"preset_sheet: {inp} is missing: run scripts/fetch-sample-data.sh")
        frames = ROOT / "bench" / "out" / "preset-sheet" / key
        frames.mkdir(parents=True, exist_ok=True)
        tiles = []
        for n in names:
            png = frames / f"{n}.png"
            log(f"{key}: {n}")
            render(binary, inp, n, a.tile, a.elevation, png)
            tiles.append(png)
        title = f"{title}: 3D Slicer's {len(names)} presets in brickcast, anterior view, elevation {a.elevation:g}°"
        sheet(tiles, names, title, a.cols, a.tile, out_dir / out_name)
        log(f"wrote {out_dir / out_name} ({(out_dir / out_name).stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    args = parse_args(sys.argv[1:])
    if Path(sys.prefix).resolve() != VENV.resolve():
        ensure_venv_and_reexec()
    main(args)
