#!/usr/bin/env python3
"""brickcast against VTK's CPU ray caster (vtkFixedPointVolumeRayCastMapper).

Renders the same volume, transfer function, view, image size, sample
distance, shading and orbit with VTK's fixed-point CPU ray caster (offscreen)
and with `brickcast bench`, alternating the two (VTK, brickcast, VTK,
brickcast, ...), each round in its own child process, so that peak RSS is
measured per renderer (os.wait4 on that child: ru_maxrss). One frame of each
renderer is saved as PNG and compared (SSIM and PSNR on luma), so that the
timings compare like with like.

Writes bench/results/compare_vtk.{json,md}, docs/images/compare_vtk.png (chart),
docs/images/compare_vtk_images.png (the frames side by side) and
bench/results/{vtk,brickcast}_<case>.png. `--quick` is a smoke run on a small
volume; it writes to bench/out/ instead and never touches the published files.

Setup (done by the script): a venv at bench/.venv-vtk (git-ignored) with
pinned vtk, numpy, matplotlib, pillow and pydicom (preset mode) from PyPI; offscreen rendering through
EGL with Mesa's software rasterizer (Debian 12: libegl1, libegl-mesa0,
libgl1-mesa-dri; installed with apt-get when missing and running as root). No
X server, Xvfb or GPU is needed: the ray casting is all on the CPU, OpenGL only
draws the finished image into the window. Set VTK_DEFAULT_OPENGL_WINDOW to use
another window class (e.g. vtkXOpenGLRenderWindow under xvfb-run).

Usage:
  cargo build --release -p brickcast-cli            # or CARGO_TARGET_DIR=... BRICKCAST=...
  python3 bench/compare_vtk.py                      # the full race (~10 min on 2 cores, more when loaded)
  python3 bench/compare_vtk.py --quick              # smoke run (~30 s)
  python3 bench/compare_vtk.py --cases 512:bone --rounds 3
  python3 bench/compare_vtk.py --volume data/CTChest4.nrrd --volume data/lidc-idri-0001
                                                    # image quality only: every Slicer preset on real CT
                                                    # (bench/vtk_presets.py; writes slicer_presets_vtk.*)
Environment: BRICKCAST (binary, default target/release/brickcast).
"""
import argparse
import json
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
VENV = ROOT / "bench" / ".venv-vtk"
PINS = ["vtk==9.7.1", "numpy==2.4.6", "matplotlib==3.11.2", "pillow==13.0.0", "pydicom==3.0.2"]
# Debian 12 packages for offscreen OpenGL without a GPU or X server (EGL + llvmpipe).
APT_PACKAGES = ["libegl1", "libegl-mesa0", "libgl1-mesa-dri"]
DEFAULT_CASES = "512:bone,512:soft-tissue,512x512x1024:bone"
QUICK_CASES = "128:bone,128:soft-tissue"
# VTK's fixed-point compositing stops a ray when the remaining transparency
# drops below 0xff / 0x8000 (vtkFixedPointVolumeRayCastHelper.h,
# VTKKWRCHelper_CompositeColorAndCheckEarlyTermination): brickcast gets the same
# early-ray-termination threshold.
VTK_ERT = round(1.0 - 255.0 / 32768.0, 4)


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="Race brickcast against VTK's vtkFixedPointVolumeRayCastMapper (CPU, offscreen): "
        "same volume, transfer function, view, image size, sample distance, shading and orbit; "
        "alternating child processes; ms/frame, fps, peak RSS, image similarity (SSIM/PSNR).",
        epilog="Creates bench/.venv-vtk (pinned vtk/numpy/matplotlib/pillow from PyPI) on first use and "
        "re-runs itself there; needs EGL + Mesa (apt-get install -y " + " ".join(APT_PACKAGES) + ", done "
        "automatically as root). Binary: $BRICKCAST (default target/release/brickcast).",
    )
    p.add_argument("--cases", default=None,
                   help=f"comma-separated DIMS:PRESET, DIMS = N (N³) or XxYxZ, PRESET a ct-* preset or a "
                   f"transfer-function .json (default: {DEFAULT_CASES})")
    p.add_argument("--rounds", type=int, default=None, help="rounds per renderer and case, alternating VTK/brickcast (default 3)")
    p.add_argument("--frames", type=int, default=None, help="timed frames per round, azimuth steps of 360°/N after one warm-up frame (default 24)")
    p.add_argument("--size", type=int, default=None, help="image width = height in pixels (default 512)")
    p.add_argument("--threads", type=int, default=2, help="render threads of both renderers (default 2)")
    p.add_argument("--sample-distance-voxels", type=float, default=0.5,
                   help="sample distance as a fraction of the smallest voxel spacing (default 0.5, brickcast's default)")
    p.add_argument("--elevation", type=float, default=None,
                   help="elevation of the orbit, degrees (default 0; 15 with --volume)")
    p.add_argument("--quick", action="store_true",
                   help=f"smoke run: {QUICK_CASES}, 4 frames, 2 rounds, 256x256; writes to bench/out/ only")
    p.add_argument("--no-images", action="store_true", help="skip the image comparison")
    p.add_argument("--out", metavar="DIR", help="write every output to DIR instead (default: bench/results and docs/images; "
                   "bench/out with --quick)")
    p.add_argument("--no-install", action="store_true", help="never run apt-get; fail with a message instead")
    p.add_argument("--volume", action="append", metavar="FILE",
                   help="preset mode (image quality only, no timing): render each preset of --presets on this real "
                   "volume (NRRD file or DICOM folder; repeatable) with both renderers at one view and report "
                   "SSIM/PSNR; writes bench/results/slicer_presets_vtk.{json,md} (see bench/vtk_presets.py)")
    p.add_argument("--presets", default="slicer",
                   help="with --volume: comma-separated preset names, or 'slicer' for all of 3D Slicer's (default)")
    p.add_argument("--vtk-child", metavar="SPEC.json", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    a.cases = a.cases or (QUICK_CASES if a.quick else DEFAULT_CASES)
    a.rounds = a.rounds or (2 if a.quick else 3)
    a.frames = a.frames or (4 if a.quick else 24)
    a.size = a.size or (256 if a.quick or a.volume else 512)
    if a.elevation is None:
        a.elevation = 15.0 if a.volume else 0.0
    if a.rounds < 1 or a.frames < 1 or a.size < 16 or a.threads < 1:
        p.error("--rounds, --frames, --threads must be >= 1 and --size >= 16")
    return a


# --------------------------------------------------------------------------
# Environment: venv, offscreen OpenGL
# --------------------------------------------------------------------------

def sh(args, **kw):
    log("+", " ".join(map(str, args)))
    return subprocess.run(list(map(str, args)), check=True, **kw)


def in_venv():
    return Path(sys.prefix).resolve() == VENV.resolve()


def ensure_venv_and_reexec():
    """Creates bench/.venv-vtk with the pinned packages (once) and re-runs this script in it."""
    py = VENV / "bin" / "python"
    stamp = VENV / ".pins"
    if not (py.exists() and stamp.exists() and stamp.read_text() == "\n".join(PINS)):
        if not py.exists():
            sh([sys.executable, "-m", "venv", VENV])
        sh([py, "-m", "pip", "install", "-q", *PINS])
        stamp.write_text("\n".join(PINS))
    os.execv(str(py), [str(py), str(Path(__file__).resolve()), *sys.argv[1:]])


PROBE = r"""
import sys
from vtkmodules.vtkCommonDataModel import vtkImageData, vtkPiecewiseFunction
from vtkmodules.vtkRenderingCore import vtkColorTransferFunction, vtkRenderer, vtkRenderWindow, vtkVolume, vtkVolumeProperty, vtkWindowToImageFilter
from vtkmodules.vtkRenderingVolume import vtkFixedPointVolumeRayCastMapper
import vtkmodules.vtkRenderingOpenGL2, vtkmodules.vtkRenderingVolumeOpenGL2
from vtkmodules.vtkCommonCore import VTK_UNSIGNED_SHORT
img = vtkImageData(); img.SetDimensions(8, 8, 8); img.AllocateScalars(VTK_UNSIGNED_SHORT, 1)
for i in range(512): img.GetPointData().GetScalars().SetValue(i, 1000)
c = vtkColorTransferFunction(); c.AddRGBPoint(0, 1, 1, 1)
o = vtkPiecewiseFunction(); o.AddPoint(0, 1.0)
prop = vtkVolumeProperty(); prop.SetColor(c); prop.SetScalarOpacity(o)
m = vtkFixedPointVolumeRayCastMapper(); m.SetInputData(img)
v = vtkVolume(); v.SetMapper(m); v.SetProperty(prop)
rw = vtkRenderWindow(); rw.SetOffScreenRendering(1); rw.SetSize(32, 32)
ren = vtkRenderer(); rw.AddRenderer(ren); ren.AddVolume(v); ren.ResetCamera()
rw.Render()
w = vtkWindowToImageFilter(); w.SetInput(rw); w.ReadFrontBufferOff(); w.Update()
centre = w.GetOutput().GetScalarComponentAsDouble(16, 16, 0, 0)
print(rw.GetClassName(), int(centre))
"""


def child_env():
    env = dict(os.environ)
    # EGL with Mesa's llvmpipe; without this VTK tries X first and warns.
    env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    return env


def check_offscreen(no_install):
    """Renders a tiny volume offscreen; installs EGL/Mesa with apt-get when that fails (as root)."""
    def probe():
        r = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=child_env(), timeout=300)
        out = r.stdout.strip().split()
        if r.returncode == 0 and len(out) == 2 and int(out[1]) > 200:
            return out[0], None
        return None, (r.stderr or r.stdout)[-2000:]

    window, err = probe()
    if window:
        return window
    log("offscreen VTK rendering failed:\n" + err)
    if no_install or os.geteuid() != 0 or not shutil.which("apt-get"):
        sys.exit("compare_vtk: VTK cannot render offscreen here. It needs EGL and Mesa's software driver: "
                 f"apt-get install -y {' '.join(APT_PACKAGES)} (as root), or an X server (xvfb-run with "
                 "VTK_DEFAULT_OPENGL_WINDOW=vtkXOpenGLRenderWindow).")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    if subprocess.run(["apt-get", "install", "-y", *APT_PACKAGES], env=env).returncode != 0:
        sh(["apt-get", "update"], env=env)
        sh(["apt-get", "install", "-y", *APT_PACKAGES], env=env)
    window, err = probe()
    if not window:
        sys.exit("compare_vtk: VTK still cannot render offscreen after installing "
                 f"{' '.join(APT_PACKAGES)}:\n{err}")
    return window


# --------------------------------------------------------------------------
# Shared helpers (parent and VTK child)
# --------------------------------------------------------------------------

def read_nrrd_header(path, allow_flips=False):
    """Header fields and the byte offset of the data of an attached NRRD. The
    space directions must be axis-aligned; with `allow_flips` they may point
    backwards (`flips` says which axes do; `spacing` is then their length)."""
    fields = {}
    with open(path, "rb") as f:
        magic = f.readline()
        if not magic.startswith(b"NRRD"):
            raise ValueError(f"{path}: not a NRRD file")
        while True:
            line = f.readline()
            if not line or line in (b"\n", b"\r\n"):
                break
            s = line.decode("ascii", "replace").strip()
            if s.startswith("#") or ":" not in s:
                continue
            k, v = s.split(":", 1)
            fields[k.strip().lower()] = v.strip().lstrip("=").strip()
        offset = f.tell()
    sizes = [int(x) for x in fields["sizes"].split()]
    if len(sizes) != 3:
        raise ValueError(f"{path}: need a 3D NRRD, sizes {sizes}")
    vecs = re.findall(r"\(([^)]*)\)", fields.get("space directions", ""))
    dirs = [[float(x) for x in v.split(",")] for v in vecs]
    if (len(dirs) != 3 or any(abs(dirs[i][j]) > 1e-9 for i in range(3) for j in range(3) if i != j)
            or any(dirs[i][i] == 0 or (dirs[i][i] < 0 and not allow_flips) for i in range(3))):
        raise ValueError(f"{path}: only axis-aligned{'' if allow_flips else ', positive'} space directions are "
                         f"supported here: {dirs}")
    spacing = [abs(dirs[i][i]) for i in range(3)]
    m = re.findall(r"\(([^)]*)\)", fields.get("space origin", "(0,0,0)"))
    origin = [float(x) for x in m[0].split(",")]
    return {"sizes": sizes, "spacing": spacing, "origin": origin, "type": fields["type"],
            "flips": [dirs[i][i] < 0 for i in range(3)],
            "encoding": fields.get("encoding", "raw"), "endian": fields.get("endian", "little"),
            "space": fields.get("space", ""), "offset": offset}


def normalize(v):
    n = sum(x * x for x in v) ** 0.5
    return [x / n for x in v]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def rotate(axis, degrees, v):
    """Rodrigues rotation of v about axis (right-handed), as brickcast's Mat3::rotation."""
    import math
    a = normalize(axis)
    s, c = math.sin(math.radians(degrees)), math.cos(math.radians(degrees))
    d = sum(a[i] * v[i] for i in range(3))
    x = cross(a, v)
    return [v[i] * c + x[i] * s + a[i] * d * (1 - c) for i in range(3)]


def camera_for(hdr, azimuth, elevation, zoom=1.0):
    """brickcast's orthographic camera (crates/core/src/camera.rs, Camera::frame with
    anterior_rotated): framed on the bounding sphere of the voxel centres, starting
    from the anterior view (at -y looking +y, head +z up), then azimuth about view-up and
    elevation about -right, as vtkCamera::Azimuth/Elevation."""
    lo = hdr["origin"]
    hi = [hdr["origin"][a] + (hdr["sizes"][a] - 1) * hdr["spacing"][a] for a in range(3)]
    center = [(lo[a] + hi[a]) / 2 for a in range(3)]
    radius = max(sum((hi[a] - lo[a]) ** 2 for a in range(3)) ** 0.5 / 2, 1e-6)
    dop, up = [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]
    dop = rotate(up, azimuth, dop)
    right = normalize(cross(dop, up))
    minus_right = [-x for x in right]
    dop, up = rotate(minus_right, elevation, dop), normalize(rotate(minus_right, elevation, up))
    distance = 3.0 * radius
    return {"focal_point": center, "position": [center[a] - dop[a] * distance for a in range(3)],
            "view_up": up, "parallel_scale": radius / zoom}


def peak_rss_mib_self():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# --------------------------------------------------------------------------
# VTK child: one round (load, warm-up, optional image, timed orbit)
# --------------------------------------------------------------------------

def save_vtk_images(rw, mapper, mapper_png, window_png):
    """Saves the frame on screen twice: the mapper's own ray-cast image (15-bit
    premultiplied RGBA, read from vtkFixedPointRayCastImage) composited over black,
    and the window as OpenGL shows it (vtkWindowToImageFilter). The window copy is
    the mapper image drawn as a texture, which resamples it (a faint one-pixel halo
    along silhouettes and some blur); the mapper image is the ray caster's output,
    which is what brickcast's PNG is compared with."""
    import ctypes

    import numpy as np
    from PIL import Image
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkRenderingCore import vtkWindowToImageFilter
    w2i = vtkWindowToImageFilter()
    w2i.SetInput(rw)
    w2i.ReadFrontBufferOff()
    w2i.SetInputBufferTypeToRGB()
    w2i.ShouldRerenderOff()
    w2i.Update()
    out = w2i.GetOutput()
    wx, wy, _ = out.GetDimensions()
    pix = vtk_to_numpy(out.GetPointData().GetScalars()).reshape(wy, wx, -1)[::-1, :, :3]
    Image.fromarray(np.ascontiguousarray(pix)).save(window_png)
    im = mapper.GetRayCastImage()
    ptr = im.GetImage()  # VTK's mangled pointer string: '_<hex address>_p_void'
    m = re.match(r"_([0-9a-fA-F]+)_p_", ptr or "")
    if not m:
        raise SystemExit(f"cannot read the mapper's ray-cast image (pointer {ptr!r})")
    (mw, mh), (uw, uh), (ox, oy) = im.GetImageMemorySize(), im.GetImageInUseSize(), im.GetImageOrigin()
    vw, vh = im.GetImageViewportSize()
    if (vw, vh) != (wx, wy) or im.GetImageSampleDistance() != 1:
        raise SystemExit(f"ray-cast image {vw}x{vh} (sample distance {im.GetImageSampleDistance()}) is not the window {wx}x{wy}")
    buf = (ctypes.c_ushort * (mw * mh * 4)).from_address(int(m.group(1), 16))
    raw = np.frombuffer(buf, dtype=np.uint16).reshape(mh, mw, 4)[:uh, :uw, :3].astype(np.int64)
    full = np.zeros((vh, vw, 3), dtype=np.uint8)  # rows bottom-up, as the viewport
    full[oy:oy + uh, ox:ox + uw] = np.clip((raw * 255 + 16383) // 32767, 0, 255).astype(np.uint8)
    Image.fromarray(np.ascontiguousarray(full[::-1])).save(mapper_png)
    return {"mapper": mapper_png, "window": window_png, "in_use": [uw, uh], "origin": [ox, oy]}


def read_nrrd_for_vtk(path, allow_flips=False):
    """The voxels of an attached NRRD (raw or gzip; 8, 16 or 32-bit integers)
    in one numpy array, x fastest, and its header (see read_nrrd_header)."""
    import gzip

    import numpy as np
    hdr = read_nrrd_header(path, allow_flips)
    dtypes = {"short": "i2", "int16": "i2", "signed short": "i2", "ushort": "u2", "unsigned short": "u2", "uint16": "u2",
              "uchar": "u1", "unsigned char": "u1", "uint8": "u1", "int": "i4", "int32": "i4", "signed int": "i4"}
    if hdr["type"] not in dtypes:
        raise SystemExit(f"unsupported NRRD type {hdr['type']}")
    dt = np.dtype(("<" if hdr["endian"] == "little" else ">") + dtypes[hdr["type"]])
    nx, ny, nz = hdr["sizes"]
    arr = np.empty(nx * ny * nz, dtype=dt)
    with open(path, "rb") as f:
        f.seek(hdr["offset"])
        src = gzip.GzipFile(fileobj=f) if hdr["encoding"] in ("gzip", "gz") else f
        if hdr["encoding"] not in ("gzip", "gz", "raw"):
            raise SystemExit(f"unsupported NRRD encoding {hdr['encoding']}")
        view, got = memoryview(arr).cast("B"), 0
        while got < len(view):
            k = src.readinto(view[got:])
            if not k:
                raise SystemExit(f"{path}: data ends after {got} of {len(view)} bytes")
            got += k
    if not dt.isnative:
        arr = arr.byteswap().view(dt.newbyteorder("="))
    return arr, hdr


def vtk_child(spec_path):
    spec = json.loads(Path(spec_path).read_text())
    t_start = time.perf_counter()
    import numpy as np
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonCore import vtkMultiThreader, vtkSMPTools, vtkVersion
    from vtkmodules.vtkCommonDataModel import vtkImageData, vtkPiecewiseFunction
    from vtkmodules.vtkRenderingCore import (vtkColorTransferFunction, vtkLight, vtkRenderer, vtkRenderWindow, vtkVolume,
                                             vtkVolumeProperty)
    from vtkmodules.vtkRenderingVolume import vtkFixedPointVolumeRayCastMapper
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (OpenGL window and display helper factories)
    import vtkmodules.vtkRenderingVolumeOpenGL2  # noqa: F401

    threads = spec["threads"]
    vtkMultiThreader.SetGlobalMaximumNumberOfThreads(threads)
    vtkMultiThreader.SetGlobalDefaultNumberOfThreads(threads)
    vtkSMPTools.Initialize(threads)

    size = spec["size"]
    rw = vtkRenderWindow()
    rw.SetOffScreenRendering(1)
    rw.SetMultiSamples(0)
    rw.SetSize(size, size)
    ren = vtkRenderer()
    ren.SetBackground(0.0, 0.0, 0.0)
    rw.AddRenderer(ren)
    rw.Render()  # GL context up before the volume: its memory is the baseline
    baseline_rss = peak_rss_mib_self()

    # The volume: the same NRRD file brickcast reads, decompressed straight into
    # one numpy buffer that vtkImageData shares (no second copy); or (preset
    # mode) a .npy the parent made from a real volume, with its geometry.
    t_load = time.perf_counter()
    if spec.get("npy"):
        arr, hdr = np.load(spec["npy"]).reshape(-1), spec["geometry"]
        nx, ny, nz = hdr["sizes"]
    else:
        arr, hdr = read_nrrd_for_vtk(spec["input"])
        nx, ny, nz = hdr["sizes"]
    img = vtkImageData()
    img.SetDimensions(nx, ny, nz)
    img.SetSpacing(*hdr["spacing"])
    img.SetOrigin(*hdr["origin"])
    scalars = numpy_to_vtk(arr, deep=False)
    scalars.SetName("values")
    img.GetPointData().SetScalars(scalars)
    load_s = time.perf_counter() - t_load

    tf = spec["tf"]
    ctf = vtkColorTransferFunction()
    for v, r, g, b in tf["colors"]:
        ctf.AddRGBPoint(v, r, g, b)
    otf = vtkPiecewiseFunction()
    for v, a in tf["opacities"]:
        otf.AddPoint(v, a)
    prop = vtkVolumeProperty()
    prop.SetColor(ctf)
    prop.SetScalarOpacity(otf)
    prop.SetScalarOpacityUnitDistance(tf["unit_distance"])
    if tf.get("gradient_opacities"):
        gtf = vtkPiecewiseFunction()
        for v, a in tf["gradient_opacities"]:
            gtf.AddPoint(v, a)
        prop.SetGradientOpacity(gtf)
    prop.SetInterpolationTypeToLinear()
    light = spec["lighting"]
    if spec["shading"]:
        prop.ShadeOn()
    else:
        prop.ShadeOff()
    prop.SetAmbient(light["ambient"])
    prop.SetDiffuse(light["diffuse"])
    prop.SetSpecular(light["specular"])
    prop.SetSpecularPower(light["specular_power"])

    mapper = vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(img)
    mapper.SetBlendModeToComposite()
    mapper.SetNumberOfThreads(threads)
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetLockSampleDistanceToInputSpacing(0)
    mapper.SetSampleDistance(spec["sample_distance_mm"])
    mapper.SetInteractiveSampleDistance(spec["sample_distance_mm"])
    mapper.SetImageSampleDistance(1.0)
    mapper.SetMinimumImageSampleDistance(1.0)
    mapper.SetMaximumImageSampleDistance(1.0)
    mapper.SetIntermixIntersectingGeometry(0)  # no geometry: no depth-buffer read per frame
    vol = vtkVolume()
    vol.SetMapper(mapper)
    vol.SetProperty(prop)
    ren.AddVolume(vol)
    # One headlight, as brickcast. VTK's default light has a black ambient colour,
    # and vtkEncodedGradientShader scales the ambient coefficient by it, so the
    # automatic light would drop brickcast's ambient term (color * ambient); a
    # white ambient colour gives color * (ambient + diffuse * |n.l|) + specular *
    # |n.h|^power, brickcast's model (two-sided lighting is on by default).
    head = vtkLight()
    head.SetLightTypeToHeadlight()
    head.SetAmbientColor(1.0, 1.0, 1.0)
    head.SetDiffuseColor(1.0, 1.0, 1.0)
    head.SetSpecularColor(1.0, 1.0, 1.0)
    head.SetIntensity(1.0)
    ren.AutomaticLightCreationOff()
    ren.RemoveAllLights()
    ren.AddLight(head)
    ren.TwoSidedLightingOn()
    cam = ren.GetActiveCamera()
    cam.ParallelProjectionOn()

    def set_view(az):
        c = camera_for(hdr, az, spec["elevation"])
        cam.SetFocalPoint(*c["focal_point"])
        cam.SetPosition(*c["position"])
        cam.SetViewUp(*c["view_up"])
        cam.SetParallelScale(c["parallel_scale"])
        ren.ResetCameraClippingRange()

    def frame(az):
        set_view(az)
        t = time.perf_counter()
        rw.Render()
        rw.WaitForCompletion()
        return (time.perf_counter() - t) * 1e3

    base_az, n = spec["azimuth"], spec["frames"]
    warm_ms = frame(base_az)  # includes the gradient and min-max volume computation
    images = None
    if spec.get("image"):
        images = save_vtk_images(rw, mapper, spec["image"], spec["window_image"])
    r0, c0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    ms, mapper_ms = [], []
    for i in range(n):
        ms.append(frame(base_az + 360.0 * i / n))
        mapper_ms.append(mapper.GetTimeToDraw() * 1e3)
    r1, wall = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter() - c0
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    result = {
        "renderer": "vtk",
        "vtk_version": vtkVersion.GetVTKVersion(),
        "window": rw.GetClassName(),
        "threads": mapper.GetNumberOfThreads(),
        "sample_distance_mm": mapper.GetSampleDistance(),
        "image_sample_distance": mapper.GetImageSampleDistance(),
        "ms": ms,
        "mapper_ms": mapper_ms,
        "warmup_ms": warm_ms,
        "load_s": load_s,
        "startup_s": t_load - t_start,
        "cpu_per_wall_timed": cpu / wall if wall > 0 else None,
        "baseline_rss_mib": baseline_rss,
        "peak_rss_mib_self": peak_rss_mib_self(),
        "images": images,
    }
    print(json.dumps(result))


# --------------------------------------------------------------------------
# Parent
# --------------------------------------------------------------------------

def machine():
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(next(l for l in open("/proc/meminfo") if l.startswith("MemTotal")).split()[1])
        mem = f", {kb / 2**20:.0f} GiB"
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs{mem}, {platform.system()} {platform.release()}"


def cpu_busy_seconds():
    """Machine-wide busy CPU seconds so far (/proc/stat), for the load from other processes."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except OSError:
        return None
    idle = v[3] + (v[4] if len(v) > 4 else 0)
    return (sum(v[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def run_child(args, env=None):
    """Runs one child; returns (stdout, rusage of that child, wall s, load info)."""
    log("+", " ".join(map(str, args)))
    busy0, t0, la0 = cpu_busy_seconds(), time.perf_counter(), os.getloadavg()[0]
    p = subprocess.Popen(list(map(str, args)), stdout=subprocess.PIPE, env=env)
    out = p.stdout.read()
    p.stdout.close()
    _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    busy1 = cpu_busy_seconds()
    if p.returncode != 0:
        sys.exit(f"compare_vtk: child failed ({p.returncode}): {' '.join(map(str, args))}")
    cpu = ru.ru_utime + ru.ru_stime
    others = None
    if busy0 is not None and busy1 is not None and wall > 0:
        others = max(0.0, (busy1 - busy0 - cpu) / wall)
    load = {"wall_s": wall, "child_cpu_s": cpu, "child_cores": cpu / wall if wall > 0 else None,
            "other_cores": others, "loadavg_1min": [la0, os.getloadavg()[0]]}
    return out.decode(), ru, load


def parse_presets():
    """ct-* presets from crates/core/src/transfer/presets.rs (the fixed, HU-valued ones)."""
    text = (ROOT / "crates" / "core" / "src" / "transfer" / "presets.rs").read_text()
    num = r"-?\d+(?:\.\d*)?"
    out = {}
    for m in re.finditer(r'"([a-z0-9-]+)"\s*=>\s*tf\(', text):
        i, depth = m.end(), 1
        while depth:
            depth += {"(": 1, ")": -1}.get(text[i], 0)
            i += 1
        parts = text[m.end():i - 1].split("&[")
        if len(parts) != 3:
            continue
        colors = []
        for v, rgb in re.findall(rf"\(\s*({num})\s*,\s*\[([^\]]*)\]\s*\)", parts[1]):
            if ";" in rgb:
                x, k = rgb.split(";")
                rgb = [float(x)] * int(k)
            else:
                rgb = [float(x) for x in rgb.split(",")]
            colors.append([float(v), *rgb])
        opac = [[float(v), float(a)] for v, a in re.findall(rf"\(\s*({num})\s*,\s*({num})\s*\)", parts[2])]
        out[m.group(1)] = {"colors": colors, "opacities": opac, "unit_distance": 1.0}
    return out


def check_tf_translation(binary, presets, workdir):
    """The translated transfer function renders exactly as the preset in brickcast itself."""
    from PIL import Image
    import numpy as np
    for name in presets:
        tfp = workdir / f"tf-{name}.json"
        tfp.write_text(json.dumps(presets[name]))
        common = ["--phantom-size", "128,128,128", "--size", "96x96", "--jitter", "off"]
        a, b = workdir / f"p-{name}.png", workdir / f"j-{name}.png"
        sh([binary, "render", *common, "--preset", name, "-o", a], stdout=subprocess.DEVNULL)
        sh([binary, "render", *common, "--tf", tfp, "-o", b], stdout=subprocess.DEVNULL)
        ia, ib = np.asarray(Image.open(a)), np.asarray(Image.open(b))
        if not np.array_equal(ia, ib):
            sys.exit(f"compare_vtk: the translated transfer function of {name} does not render as the preset "
                     "(presets.rs changed format?)")
        log(f"  transfer function {name}: translation renders identically to --preset")


def ssim(x, y, L=255.0):
    """Mean SSIM (Wang et al. 2004): 11x11 Gaussian window, sigma 1.5, K1 0.01, K2 0.03."""
    import numpy as np
    from numpy.lib.stride_tricks import sliding_window_view as sw
    r = 5
    g = np.exp(-(np.arange(-r, r + 1) ** 2) / (2 * 1.5 ** 2))
    g /= g.sum()

    def f(a):
        return sw(sw(a, 2 * r + 1, axis=1) @ g, 2 * r + 1, axis=0) @ g

    x, y = x.astype(np.float64), y.astype(np.float64)
    c1, c2 = (0.01 * L) ** 2, (0.03 * L) ** 2
    mx, my = f(x), f(y)
    sxx, syy, sxy = f(x * x) - mx * mx, f(y * y) - my * my, f(x * y) - mx * my
    m = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    return float(m.mean())


def similarity(a_png, b_png):
    import numpy as np
    from PIL import Image
    a = np.asarray(Image.open(a_png).convert("RGB"), dtype=np.float64)
    b = np.asarray(Image.open(b_png).convert("RGB"), dtype=np.float64)
    if a.shape != b.shape:
        raise SystemExit(f"image sizes differ: {a_png} {a.shape} vs {b_png} {b.shape}")
    luma = np.array([0.2126, 0.7152, 0.0722])
    ya, yb = a @ luma, b @ luma
    mse = float(((ya - yb) ** 2).mean())
    psnr = float("inf") if mse == 0 else 10 * np.log10(255.0 ** 2 / mse)
    fg = (ya > 2) | (yb > 2)
    res = {"ssim_luma": ssim(ya, yb), "psnr_luma_db": psnr,
           "foreground_fraction": float(fg.mean()),
           "coverage_brickcast": float((ya > 2).mean()), "coverage_vtk": float((yb > 2).mean())}
    if fg.any():
        rows, cols = np.where(fg.any(1))[0], np.where(fg.any(0))[0]
        pad = 8
        r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, ya.shape[0])
        c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, ya.shape[1])
        res["ssim_luma_object"] = ssim(ya[r0:r1, c0:c1], yb[r0:r1, c0:c1])
        res["object_box"] = [int(c0), int(r0), int(c1), int(r1)]
        d = np.abs(ya - yb)[fg]
        res["mean_abs_diff_luma_foreground"] = float(d.mean())
        res["mean_luma_foreground"] = {"brickcast": float(ya[fg].mean()), "vtk": float(yb[fg].mean())}
    return res


def median(v):
    s = sorted(v)
    n = len(s)
    return s[n // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2


def parse_case(text):
    dims_s, preset = text.split(":", 1)
    if "x" in dims_s:
        dims = [int(x) for x in dims_s.split("x")]
    else:
        dims = [int(dims_s)] * 3
    if len(dims) != 3:
        raise SystemExit(f"bad case {text}: DIMS is N or XxYxZ")
    name = ("x".join(map(str, dims)) if len(set(dims)) > 1 else f"{dims[0]}") + "-" + Path(preset).stem
    return {"name": name, "dims": dims, "preset": preset}


def phantom(binary, dims):
    path = DATA / f"phantom-{dims[0]}x{dims[1]}x{dims[2]}.nrrd"  # shared with bench/figures.py
    if not path.exists():
        DATA.mkdir(exist_ok=True)
        sh([binary, "phantom", "-o", path, "--size", ",".join(map(str, dims))])
    return path


def rel(p):
    p = Path(p).resolve()
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(p)


def git_info():
    def git(*a):
        r = subprocess.run(["git", "-C", str(ROOT), *a], capture_output=True, text=True)
        return r.stdout.strip() if r.returncode == 0 else None
    dirty = git("status", "--porcelain", "--", "crates")
    return {"commit": git("rev-parse", "--short", "HEAD"), "crates_dirty": bool(dirty)}


def main(a):
    import numpy as np  # noqa: F401  (venv check)
    binary = Path(os.environ.get("BRICKCAST", ROOT / "target" / "release" / "brickcast")).resolve()
    if not binary.exists():
        sys.exit(f"compare_vtk: no brickcast binary at {binary}: build it (cargo build --release -p brickcast-cli) "
                 "or set BRICKCAST")
    window = check_offscreen(a.no_install)
    log(f"offscreen VTK rendering works ({window})")
    results_dir = Path(a.out).resolve() if a.out else ROOT / "bench" / ("out" if a.quick else "results")
    images_dir = Path(a.out).resolve() if a.out else ROOT / "bench" / "out" if a.quick else ROOT / "docs" / "images"
    results_dir.mkdir(parents=True, exist_ok=True)
    images_dir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="compare-vtk-"))
    presets = parse_presets()
    cases = [parse_case(c) for c in a.cases.split(",") if c.strip()]
    tfs = {}
    for c in cases:
        p = c["preset"]
        if p.endswith(".json"):
            tfs[p] = json.loads(Path(p).read_text())
            tfs[p].setdefault("unit_distance", 1.0)
        elif p in presets:
            tfs[p] = presets[p]
        else:
            sys.exit(f"compare_vtk: unknown preset {p} (fixed presets: {', '.join(presets)}; or a .json)")
    check_tf_translation(binary, {p: tfs[p] for p in tfs if not p.endswith(".json")}, work)
    version = subprocess.run([binary, "--version"], capture_output=True, text=True).stdout.strip()
    lighting = {"ambient": 0.25, "diffuse": 0.75, "specular": 0.3, "specular_power": 24.0}  # brickcast's Lighting::default()
    command = "python3 bench/compare_vtk.py" + ("" if len(sys.argv) == 1 else " " + " ".join(sys.argv[1:]))
    meta = {
        "command": command, "date": time.strftime("%Y-%m-%d %H:%M"), "machine": machine(),
        "brickcast": {"binary": str(binary), "version": version, **git_info(),
                      "binary_mtime": time.strftime("%Y-%m-%d %H:%M", time.localtime(binary.stat().st_mtime))},
        "vtk_pins": PINS, "python": platform.python_version(), "offscreen_window": window,
        "threads": a.threads, "size": a.size, "frames": a.frames, "rounds": a.rounds,
        "elevation": a.elevation, "sample_distance_voxels": a.sample_distance_voxels,
        "lighting": lighting, "ert": VTK_ERT, "jitter": "off",
    }
    out_cases = []
    t_all = time.perf_counter()
    for c in cases:
        inp = phantom(binary, c["dims"])
        hdr = read_nrrd_header(inp)
        sd = a.sample_distance_voxels * min(hdr["spacing"])
        volume_mib = c["dims"][0] * c["dims"][1] * c["dims"][2] * 2 / 2**20
        tf = tfs[c["preset"]]
        tf_json = work / f"tf-{c['name']}.json"
        tf_json.write_text(json.dumps(tf))
        bc_tf = ["--tf", tf_json] if c["preset"].endswith(".json") else ["--preset", c["preset"]]
        bc_flags = [*bc_tf, "--size", f"{a.size}x{a.size}", "--projection", "ortho", "--shading", "on",
                    "--sample-distance", repr(sd), "--jitter", "off", "--ert", VTK_ERT,
                    "--threads", a.threads, "--smt", 1, "--elevation", a.elevation]
        log(f"\n=== {c['name']}: {hdr['sizes']} at {hdr['spacing']} mm, sample distance {sd} mm")
        spec = {"input": str(inp), "tf": tf, "size": a.size, "sample_distance_mm": sd, "shading": True,
                "lighting": lighting, "threads": a.threads, "frames": a.frames, "azimuth": 0.0,
                "elevation": a.elevation, "image": None}
        case = {**c, "input": str(inp.relative_to(ROOT)) if inp.is_relative_to(ROOT) else str(inp),
                "spacing": hdr["spacing"], "sample_distance_mm": sd, "volume_mib": volume_mib,
                "vtk_rounds": [], "brickcast_rounds": []}
        vtk_png = results_dir / f"vtk_{c['name']}.png"
        vtk_win_png = results_dir / f"vtk_window_{c['name']}.png"
        bc_png = results_dir / f"brickcast_{c['name']}.png"
        if not a.no_images:
            out, _, _ = run_child([binary, "render", inp, *bc_flags, "-o", bc_png])
        for r in range(a.rounds):
            # VTK round (the first also saves its warm-up frame, azimuth 0, as PNG)
            s = dict(spec, image=str(vtk_png) if (r == 0 and not a.no_images) else None, window_image=str(vtk_win_png))
            sp = work / f"spec-{c['name']}-{r}.json"
            sp.write_text(json.dumps(s))
            out, ru, load = run_child([sys.executable, Path(__file__).resolve(), "--vtk-child", sp], env=child_env())
            j = json.loads(out.strip().splitlines()[-1])
            j.update(peak_rss_mib=ru.ru_maxrss / 1024.0, load=load)
            case["vtk_rounds"].append(j)
            log(f"  VTK round {r + 1}: median {median(j['ms']):.0f} ms/frame (warm-up {j['warmup_ms'] / 1e3:.1f} s), "
                f"peak RSS {j['peak_rss_mib']:.0f} MiB, {load['child_cores']:.2f} cores used, others {load['other_cores'] or 0:.2f}")
            # brickcast round
            out, ru, load = run_child([binary, "bench", inp, "--json", "--frames", a.frames, *bc_flags])
            j = json.loads(out.strip().splitlines()[-1])
            j.update(peak_rss_mib_rusage=ru.ru_maxrss / 1024.0, load=load)
            case["brickcast_rounds"].append(j)
            log(f"  brickcast round {r + 1}: median {j['median_ms']:.0f} ms/frame, peak RSS {j['peak_rss_mib_rusage']:.0f} MiB, "
                f"{load['child_cores']:.2f} cores used, others {load['other_cores'] or 0:.2f}")
        vtk_ms = [x for j in case["vtk_rounds"] for x in j["ms"]]
        # brickcast bench reports per-round statistics only: pool the per-round medians.
        bc_meds = [j["median_ms"] for j in case["brickcast_rounds"]]
        vtk_meds = [median(j["ms"]) for j in case["vtk_rounds"]]
        case["vtk"] = {"median_ms": median(vtk_meds), "round_medians_ms": vtk_meds,
                       "min_ms": min(vtk_ms), "max_ms": max(vtk_ms),
                       "median_mapper_ms": median([median(j["mapper_ms"]) for j in case["vtk_rounds"]]),
                       "peak_rss_mib": max(j["peak_rss_mib"] for j in case["vtk_rounds"]),
                       "baseline_rss_mib": max(j["baseline_rss_mib"] for j in case["vtk_rounds"]),
                       "warmup_s": median([j["warmup_ms"] / 1e3 for j in case["vtk_rounds"]]),
                       "load_s": median([j["load_s"] for j in case["vtk_rounds"]])}
        case["brickcast"] = {"median_ms": median(bc_meds), "round_medians_ms": bc_meds,
                             "min_ms": min(j["min_ms"] for j in case["brickcast_rounds"]),
                             "max_ms": max(j["max_ms"] for j in case["brickcast_rounds"]),
                             "peak_rss_mib": max(j["peak_rss_mib_rusage"] for j in case["brickcast_rounds"]),
                             "load_s": median([j.get("load_s", float("nan")) for j in case["brickcast_rounds"]]),
                             "prepare_s": median([j.get("prepare_s", float("nan")) for j in case["brickcast_rounds"]])}
        for k in ("vtk", "brickcast"):
            case[k]["fps"] = 1e3 / case[k]["median_ms"]
            case[k]["rss_x_volume"] = case[k]["peak_rss_mib"] / volume_mib
            rounds = case[f"{k}_rounds"]
            case[k]["child_cores"] = median([j["load"]["child_cores"] for j in rounds])
            case[k]["other_cores"] = median([j["load"]["other_cores"] or 0.0 for j in rounds])
        case["ratio_vtk_over_brickcast"] = case["vtk"]["median_ms"] / case["brickcast"]["median_ms"]
        if not a.no_images:
            case["images"] = {"brickcast": rel(bc_png), "vtk": rel(vtk_png),
                              "vtk_window": rel(vtk_win_png),
                              **similarity(bc_png, vtk_png),
                              "window": similarity(bc_png, vtk_win_png)}
            log(f"  similarity: SSIM {case['images']['ssim_luma']:.3f} (object {case['images'].get('ssim_luma_object', float('nan')):.3f}), "
                f"PSNR {case['images']['psnr_luma_db']:.1f} dB")
        log(f"  => VTK {case['vtk']['median_ms']:.0f} ms, brickcast {case['brickcast']['median_ms']:.0f} ms, "
            f"ratio {case['ratio_vtk_over_brickcast']:.1f}x")
        out_cases.append(case)
    meta["total_minutes"] = (time.perf_counter() - t_all) / 60
    if out_cases:
        meta["brickcast"]["isa"] = out_cases[0]["brickcast_rounds"][0].get("settings", {}).get("isa")
    meta["vtk_version"] = out_cases[0]["vtk_rounds"][0]["vtk_version"] if out_cases else None
    write_outputs(results_dir, images_dir, meta, out_cases, a)
    shutil.rmtree(work, ignore_errors=True)


def write_outputs(results_dir, images_dir, meta, cases, a):
    (results_dir / "compare_vtk.json").write_text(json.dumps({"meta": meta, "cases": cases}, indent=1))
    header = ["case", "VTK ms/frame", "brickcast ms/frame", "VTK / brickcast", "VTK peak RSS MiB",
              "brickcast peak RSS MiB", "SSIM luma (image / object box)", "PSNR luma dB (mapper / window)"]
    rows = []
    for c in cases:
        v, b = c["vtk"], c["brickcast"]
        im = c.get("images", {})
        rows.append([
            f"{'×'.join(map(str, c['dims']))} {c['preset']}",
            f"{v['median_ms']:.0f} ({v['fps']:.2f} fps)",
            f"{b['median_ms']:.0f} ({b['fps']:.2f} fps)",
            f"{c['ratio_vtk_over_brickcast']:.1f}×",
            f"{v['peak_rss_mib']:.0f} ({v['rss_x_volume']:.2f}×)",
            f"{b['peak_rss_mib']:.0f} ({b['rss_x_volume']:.2f}×)",
            f"{im['ssim_luma']:.3f} / {im.get('ssim_luma_object', float('nan')):.3f}" if im else "—",
            f"{im['psnr_luma_db']:.1f} / {im['window']['psnr_luma_db']:.1f}" if im else "—",
        ])
    note = (f"{meta['size']}×{meta['size']}, orthographic, shading on (ambient 0.25, diffuse 0.75, specular 0.3, power 24, "
            f"headlight), sample distance {meta['sample_distance_voxels']} × the smallest spacing, linear interpolation, "
            f"early ray termination at {meta['ert']} (VTK's), no jitter, {meta['threads']} threads each; orbit of "
            f"{meta['frames']} frames (azimuth steps of {360 / meta['frames']:g}°, elevation {meta['elevation']:g}°) after one "
            f"warm-up frame; median of the per-round medians over {meta['rounds']} alternating rounds per renderer. "
            f"Peak RSS: ru_maxrss of that renderer's child process (× the 16-bit volume). Similarity: brickcast's PNG "
            f"against VTK's frame at azimuth 0 (the mapper's ray-cast image; 'window' = as OpenGL draws it), luma "
            f"(Rec. 709), SSIM with an 11×11 Gaussian window over the whole image and over the object's box. VTK {meta['vtk_version']} "
            f"(PyPI wheel), window {meta['offscreen_window']}; {meta['brickcast']['version']} "
            f"{'(kernel ' + meta['brickcast']['isa'] + ') ' if meta['brickcast'].get('isa') else ''}built {meta['brickcast']['binary_mtime']} at "
            f"{meta['brickcast']['commit']}{' + uncommitted crates/ changes' if meta['brickcast']['crates_dirty'] else ''}.")
    loads = []
    for c in cases:
        loads.append(f"{c['name']}: VTK used {c['vtk']['child_cores']:.2f} cores, brickcast {c['brickcast']['child_cores']:.2f} "
                     f"(whole process incl. loading); other processes {c['vtk']['other_cores']:.2f} / {c['brickcast']['other_cores']:.2f} cores")
    extra = []
    for c in cases:
        v, b = c["vtk"], c["brickcast"]
        rounds = " / ".join(f"{x:.0f}" for x in v["round_medians_ms"]) + " — " + " / ".join(f"{x:.0f}" for x in b["round_medians_ms"])
        extra.append(f"| {c['name']} | {rounds} | {v['load_s']:.1f} s + first frame {v['warmup_s']:.1f} s | "
                     f"{b['load_s']:.1f} s + prepare {b['prepare_s']:.1f} s | {v['baseline_rss_mib']:.0f} MiB | "
                     f"{v['median_mapper_ms']:.0f} ms |")
    lines = [f"<!-- compare_vtk: {meta['command']} — {meta['machine']} — {meta['date']} -->", note, "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", "| case | round medians ms, VTK — brickcast (in run order) | VTK: load + first frame (gradients, min-max volume) "
              "| brickcast: load + prepare (bricking, octree) | VTK RSS before the volume (Python, VTK, GL) "
              "| VTK mapper's own time per frame (TimeToDraw) |", "|---|---|---|---|---|---|"]
    lines += extra
    lines += ["", "Load during the run (child CPU time / wall; other processes from /proc/stat): " + "; ".join(loads) + "."]
    (results_dir / "compare_vtk.md").write_text("\n".join(lines) + "\n")
    print((results_dir / "compare_vtk.md").read_text())
    chart(images_dir, cases, meta)
    if cases and all("images" in c for c in cases):
        image_grid(images_dir, cases)


def chart(images_dir, cases, meta):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    labels = [f"{'×'.join(map(str, c['dims'])) if len(set(c['dims'])) > 1 else str(c['dims'][0]) + '³'}\n{c['preset']}" for c in cases]
    x = np.arange(len(cases))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    colors = {"vtk": "#7a8a9a", "brickcast": "#c8a15a"}
    for i, (k, name) in enumerate([("vtk", "VTK FixedPoint"), ("brickcast", "brickcast")]):
        ys = [c[k]["median_ms"] for c in cases]
        lo = [c[k]["median_ms"] - min(c[k]["round_medians_ms"]) for c in cases]
        hi = [max(c[k]["round_medians_ms"]) - c[k]["median_ms"] for c in cases]
        ax1.bar(x + (i - 0.5) * 0.38, ys, 0.38, yerr=[lo, hi], capsize=3, label=name, color=colors[k])
        rss = [c[k]["peak_rss_mib"] for c in cases]
        ax2.bar(x + (i - 0.5) * 0.38, rss, 0.38, label=name, color=colors[k])
    top = max(max(c[k]["round_medians_ms"]) for c in cases for k in ("vtk", "brickcast"))
    for xi, c in zip(x, cases):
        r = c["ratio_vtk_over_brickcast"]
        ax1.text(xi, top * 1.05, f"brickcast {r:.1f}× faster" if r >= 1 else f"VTK {1 / r:.1f}× faster",
                 ha="center", fontsize=8)
        ax2.hlines(c["volume_mib"], xi - 0.4, xi + 0.4, colors="k", linestyles="dashed", lw=0.8)
    ax1.set_ylim(0, top * 1.15)
    ax1.set_ylabel("ms / frame (median; bars: round range)")
    ax1.set_xticks(x, labels)
    ax2.legend(fontsize=8, loc="upper left")
    ax1.set_title("time per frame")
    ax2.set_ylabel("peak RSS MiB (dashed: 16-bit volume)")
    ax2.set_xticks(x, labels)
    ax2.set_title("peak memory of the process")
    fig.suptitle(f"brickcast vs vtkFixedPointVolumeRayCastMapper, {meta['size']}×{meta['size']}, {meta['threads']} threads, "
                 f"{meta['date'][:10]}", fontsize=10)
    fig.tight_layout()
    fig.savefig(images_dir / "compare_vtk.png", dpi=110)
    plt.close(fig)


def image_grid(images_dir, cases):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from PIL import Image
    fig, axes = plt.subplots(len(cases), 3, figsize=(9, 3.1 * len(cases)), squeeze=False)
    luma = np.array([0.2126, 0.7152, 0.0722])
    for row, c in zip(axes, cases):
        a = np.asarray(Image.open(ROOT / c["images"]["brickcast"]).convert("RGB"))
        b = np.asarray(Image.open(ROOT / c["images"]["vtk"]).convert("RGB"))  # ROOT / absolute = absolute
        d = np.abs(a.astype(float) @ luma - b.astype(float) @ luma)
        row[0].imshow(a)
        row[1].imshow(b)
        row[2].imshow(np.clip(d * 4, 0, 255), cmap="magma", vmin=0, vmax=255)
        row[0].set_title(f"brickcast — {c['name']}", fontsize=9)
        row[1].set_title("VTK FixedPoint", fontsize=9)
        row[2].set_title(f"|Δ luma| × 4 (SSIM {c['images']['ssim_luma']:.3f}, PSNR {c['images']['psnr_luma_db']:.1f} dB)", fontsize=8)
        for ax in row:
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(images_dir / "compare_vtk_images.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    args = parse_args(sys.argv[1:])
    if args.vtk_child:
        vtk_child(args.vtk_child)
    else:
        if not in_venv():
            ensure_venv_and_reexec()
        if args.volume:
            sys.path.insert(0, str(Path(__file__).resolve().parent))
            import vtk_presets
            vtk_presets.main(args)
        else:
            main(args)
