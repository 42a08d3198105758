"""Many volumes, many processes: pickling, forked children, and a dask LocalCluster.

The dask test runs examples/06_dask_cohort.py as a user would (a LocalCluster
of 2 worker processes) on a folder with three volumes and a broken file, and
checks every PNG against the same render in this process. It skips when
dask.distributed is not installed (run-tests.sh installs it).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import brickcast
from _helpers import read_png, write_nrrd

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def tf_with_everything():
    return brickcast.TransferFunction(
        [(-200, 0.9, 0.6, 0.5), (300, 1.0, 1.0, 0.9), (1200, 1.0, 1.0, 1.0)],
        [(-200, 0.0), (150, 0.15), (700, 0.8)],
        unit_distance=0.7,
        gradient_opacities=[(0, 0.2), (40, 1.0)],
        shading=True,
        lighting={"ambient": 0.2, "diffuse": 0.7, "specular": 0.3, "specular_power": 12.0},
    )


def blob(n=40, seed=0):
    """A smooth CT-like blob in HU, [z, y, x] int16, different per seed."""
    rng = np.random.default_rng(seed)
    z, y, x = np.mgrid[0:n, 0:n, 0:n].astype(np.float32) / n - 0.5
    c = rng.uniform(-0.1, 0.1, 3)
    r = np.sqrt((x - c[0]) ** 2 + (y - c[1]) ** 2 + ((z - c[2]) * 1.3) ** 2)
    hu = np.where(r < 0.35, 40.0, -1000.0) + np.where(r < 0.18, 900.0, 0.0)
    return hu.astype(np.int16)


# --- pickling ----------------------------------------------------------------------------------


def test_transfer_function_pickles_with_its_gradient_opacity_and_material():
    tf = tf_with_everything()
    back = pickle.loads(pickle.dumps(tf))
    assert back.to_json() == tf.to_json()
    assert back.gradient_opacities == tf.gradient_opacities
    assert back.lighting == tf.lighting and back.shading is True
    v = brickcast.Volume(blob(), spacing=(0.8, 0.8, 1.0))
    r = brickcast.Renderer(threads=1)
    assert np.array_equal(r.render(v, back, size=(48, 40)), r.render(v, tf, size=(48, 40)))


@pytest.mark.parametrize(
    "camera",
    [
        brickcast.Camera(azimuth=31.7, elevation=-12.25, roll=3.0, zoom=1.3, pan=(0.1, -0.05)),
        brickcast.Camera(projection="perspective", view_angle=25.0, dolly=1.7),
        brickcast.Camera(position=(10.0, -300.0, 20.0), focal_point=(1.0, 2.0, 3.0), view_up=(0, 0, 1), projection="perspective"),
    ],
)
def test_camera_pickles_exactly(camera):
    back = pickle.loads(pickle.dumps(camera))
    assert back == camera and repr(back) == repr(camera)


def test_renderer_pickles_as_its_arguments_and_volumes_refuse_with_advice():
    r = brickcast.Renderer(threads=1, brick=16, traversal="ray")
    back = pickle.loads(pickle.dumps(r))
    assert repr(back) == repr(r)
    v = brickcast.Volume(blob(24), spacing=(1, 1, 1))
    assert np.array_equal(back.render(v, "bone", size=(24, 24)), r.render(v, "bone", size=(24, 24)))
    with pytest.raises(TypeError, match=r"brickcast\.load\(path\)"):
        pickle.dumps(v)
    labels = brickcast.Labels(np.ones((4, 4, 4), dtype=np.uint8), like=brickcast.Volume(blob(4)))
    with pytest.raises(TypeError, match=r"brickcast\.load_labels\(path\)"):
        pickle.dumps(labels)


# --- fork --------------------------------------------------------------------------------------


def _child_render(seed):
    v = brickcast.Volume(blob(32, seed), spacing=(1, 1, 1))
    return brickcast.render(v, "bone", brickcast.Camera(azimuth=20), size=(32, 32))


@pytest.mark.skipif(sys.platform != "linux", reason="fork is the Linux multiprocessing default")
def test_a_forked_child_renders_after_the_parent_did():
    # The parent's pools (the default renderer's, the loader's) have no threads in a
    # forked child; before they were keyed on the process id the child hung here.
    want = [_child_render(s) for s in (1, 2)]
    brickcast.phantom((24, 24, 24))
    with multiprocessing.get_context("fork").Pool(2) as pool:
        got = pool.map_async(_child_render, (1, 2)).get(timeout=60)
    for w, g in zip(want, got):
        assert np.array_equal(w, g)


# --- dask --------------------------------------------------------------------------------------


def test_the_dask_example_renders_a_folder_on_a_local_cluster(tmp_path):
    pytest.importorskip("distributed")
    folder, out = tmp_path / "cohort", tmp_path / "png"
    folder.mkdir()
    spacing = (0.9, 0.9, 1.2)
    for seed in range(3):
        write_nrrd(folder / f"ct{seed}.nrrd", blob(40, seed), spacing=spacing)
    good = (folder / "ct0.nrrd").read_bytes()
    (folder / "broken.nrrd").write_bytes(good[: len(good) // 2])  # truncated data
    (folder / ".hidden").write_text("not a task")

    args = ["--workers", "2", "--threads", "1", "--size", "64x48", "--preset", "bone", "--azimuth", "30", "--elevation", "10"]
    p = subprocess.run(
        [sys.executable, str(EXAMPLES / "06_dask_cohort.py"), str(folder), str(out), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    # One task failed, so the exit status says so; every other task finished.
    assert p.returncode == 1, p.stdout + p.stderr
    assert "3 of 4 rendered" in p.stdout
    rows = json.loads((out / "report.json").read_text())
    assert [Path(r["input"]).name for r in rows] == ["broken.nrrd", "ct0.nrrd", "ct1.nrrd", "ct2.nrrd"]
    broken = rows[0]
    assert broken["png"] is None and "broken.nrrd" in broken["error"], broken
    assert "broken.nrrd" in p.stderr
    # Work went to worker processes (at most the 2 of the cluster), not to this one.
    pids = {r["worker_pid"] for r in rows}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2

    tf = brickcast.TransferFunction.preset("bone")
    camera = brickcast.Camera(azimuth=30, elevation=10)
    r = brickcast.Renderer(threads=1)
    for row in rows[1:]:
        assert row["error"] is None, row
        want = r.render(brickcast.load(row["input"]), tf, camera, size=(64, 48))
        got = read_png(row["png"])
        assert got.shape == (48, 64, 4)
        assert np.array_equal(got, want), row["input"]
    assert sorted(x.name for x in out.iterdir()) == ["ct0.png", "ct1.png", "ct2.png", "report.json"]


def test_example_png_names_are_unique():
    import importlib.util

    spec = importlib.util.spec_from_file_location("cohort", EXAMPLES / "06_dask_cohort.py")
    cohort = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cohort)
    got = cohort.png_names(["in/ct.nrrd", "in/ct.nhdr", "in/b.nii.gz", "in/s.ome.zarr", "in/series"])
    assert got == ["ct.nrrd.png", "ct.nhdr.png", "b.png", "s.png", "series.png"]


def test_save_png_from_threads_and_bytes_paths(tmp_path):
    import threading

    img = np.zeros((8, 9, 4), dtype=np.uint8)
    img[..., 3] = 255
    target = tmp_path / "same.png"
    errors = []

    def save(v):
        try:
            brickcast.save_png(target, img + v)
        except Exception as e:  # pragma: no cover - the failure being tested for
            errors.append(e)

    threads = [threading.Thread(target=save, args=(v,)) for v in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert read_png(target).shape == (8, 9, 4)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same.png"]  # no temporary left
    brickcast.save_png(os.fsencode(tmp_path / "b.png"), img)
    assert np.array_equal(read_png(tmp_path / "b.png"), img)
