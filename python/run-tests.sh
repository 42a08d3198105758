#!/usr/bin/env bash
# Builds the Python package into a fresh venv and runs python/tests with pytest.
#
#   python/run-tests.sh [pytest args...]
#
# Everything comes from PyPI with pip (maturin through the build backend).
# The optional interop packages (SimpleITK, nibabel, imageio + Pillow,
# IPython, VTK and PyVista, pinned as bench/compare_vtk.py pins VTK;
# highdicom, which writes the DICOM SEG test; dask and distributed for the
# LocalCluster test; zarr and ome-zarr, which write the OME-Zarr tests'
# stores: zarr 3.4.2 and ome-zarr 0.21.0 need Python >= 3.12, so on 3.11
# the last releases for it, zarr 3.1.6 and ome-zarr 0.18.0, by environment
# marker) are installed one by one; a test whose package did not install skips. napari is heavy (Qt): set BRICKCAST_TEST_NAPARI=1 to install it too.
#
# Cargo builds go to $CARGO_TARGET_DIR (default: the repository's target/),
# so after `cargo build --release -p brickcast-cli` the wheel reuses the
# release artifacts of the shared crates. The CLI binary is built here for
# the pixel-identity tests and passed on as $BRICKCAST_CLI.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
repo=$PWD
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$repo/target}"
venv="${BRICKCAST_VENV:-$CARGO_TARGET_DIR/python-venv}"
pip_q() { "$venv/bin/python" -m pip install --disable-pip-version-check -q "$@"; }

t0=$(date +%s)
echo "--- brickcast CLI (release) for the pixel-identity tests"
cargo build --release -q -p brickcast-cli
export BRICKCAST_CLI="$CARGO_TARGET_DIR/release/brickcast"

echo "--- venv $venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
pip_q pytest numpy

echo "--- pip install ./python (maturin, release)"
pip_q --force-reinstall --no-deps ./python  # numpy, its one dependency, is in already

echo "--- optional interop packages (tests skip those that did not install)"
optional=(SimpleITK nibabel imageio pillow ipython vtk==9.7.1 pyvista==0.49.1 highdicom==0.28.2 dask==2026.8.0 distributed==2026.8.0
  "zarr==3.4.2; python_version >= '3.12'" "ome-zarr==0.21.0; python_version >= '3.12'"
  "zarr==3.1.6; python_version < '3.12'" "ome-zarr==0.18.0; python_version < '3.12'")
if [ "${BRICKCAST_TEST_NAPARI:-0}" = 1 ]; then
  # napari draws with OpenGL: Xvfb and Qt's xcb libraries from Debian (as root), ~1.5 min of PyPI downloads.
  optional+=("napari[pyqt5]")
  if [ "$(id -u)" = 0 ] && ! command -v xvfb-run >/dev/null; then
    apt-get update -q >/dev/null && apt-get install -y -q xvfb xauth libxkbcommon-x11-0 libxcb-icccm4 libxcb-image0 \
      libxcb-keysyms1 libxcb-randr0 libxcb-render-util0 libxcb-xinerama0 libxcb-xfixes0 libxcb-shape0 libxcb-cursor0 \
      libdbus-1-3 libfontconfig1 >/dev/null || echo "    xvfb: not installed (the napari viewer test will skip)"
  fi
fi
for p in "${optional[@]}"; do
  if ! pip_q "$p" >/dev/null 2>&1; then
    echo "    $p: not installed (its tests will skip)"
  fi
done
echo "    setup took $(($(date +%s) - t0)) s"

echo "--- pytest"
# From the repository root with the venv's pytest script: neither puts
# python/ (the package sources, without the native module) on sys.path.
exec "$venv/bin/pytest" python/tests -q -rs "$@"
