"""A napari image layer fed by brickcast renderings: drag on it to orbit the camera.

    python 05_napari.py [VOLUME] [--preset bone] [--size 512]

Possible, with one limit: napari's own 3D canvas draws its layers with its
OpenGL renderer, so brickcast cannot plug into it as a 3D layer. What works
is a 2D RGB(A) layer whose pixels brickcast renders on the CPU: the layer
shows the rendering, a mouse drag on it orbits brickcast's camera (azimuth,
elevation) and re-renders, and a preset menu switches transfer functions.
One Renderer keeps the bricks, so a frame is only the raycast itself; the
render releases the GIL. For big images, move `refresh` to a
`napari.qt.threading.thread_worker` so the GUI never waits.

`OrbitFeeder` has no napari dependency; `attach` wires it to a viewer.
"""

import argparse
from pathlib import Path

import brickcast


class OrbitFeeder:
    """Renders `volume` for a camera that mouse drags orbit."""

    degrees_per_pixel = 0.5

    def __init__(self, volume, tf="bone", size=(512, 512)):
        self.volume, self.tf, self.size = volume, tf, size
        self.renderer = brickcast.Renderer()
        self.camera = brickcast.Camera(elevation=15)

    def frame(self):
        return self.renderer.render(self.volume, self.tf, self.camera, size=self.size)

    def drag(self, d_rows, d_cols):
        """Orbit by a mouse motion in image pixels: right turns the volume right, down looks from above."""
        self.camera.azimuth -= d_cols * self.degrees_per_pixel
        self.camera.elevation = max(-89.0, min(89.0, self.camera.elevation + d_rows * self.degrees_per_pixel))


def attach(viewer, feeder, name="brickcast"):
    """Adds the layer, its drag-to-orbit callback and a preset menu to a napari viewer."""
    layer = viewer.add_image(feeder.frame(), rgb=True, name=name)
    camera = viewer.scene.camera if hasattr(viewer, "scene") else viewer.camera  # napari >= 0.9 / older
    if hasattr(camera, "mouse_pan"):
        camera.mouse_pan = False  # drags orbit the volume instead of panning the canvas

    def refresh():
        layer.data = feeder.frame()

    def orbit(layer, event):
        last = event.position
        yield
        while event.type == "mouse_move":
            feeder.drag(event.position[-2] - last[-2], event.position[-1] - last[-1])
            last = event.position
            refresh()
            yield

    layer.mouse_drag_callbacks.append(orbit)
    try:
        from magicgui import magicgui

        @magicgui(preset={"choices": list(brickcast.presets())}, auto_call=True)
        def transfer_function(preset: str = "bone"):
            feeder.tf = preset
            refresh()

        viewer.window.add_dock_widget(transfer_function, area="right")
    except ImportError:
        pass
    return layer, refresh, orbit


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("volume", nargs="?", type=Path)
    ap.add_argument("--preset", default="bone")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--small", action="store_true", help="tiny phantom, hidden viewer, one simulated drag, then exit")
    ap.add_argument("--screenshot", type=Path, help="with --small: save a screenshot of the viewer window")
    a = ap.parse_args(argv)
    vol = brickcast.load(a.volume) if a.volume else brickcast.phantom((32,) * 3 if a.small else (192,) * 3)
    feeder = OrbitFeeder(vol, a.preset, (48, 48) if a.small else (a.size, a.size))

    import napari

    viewer = napari.Viewer(show=not a.small, ndisplay=2)
    layer, refresh, orbit = attach(viewer, feeder)
    if a.small:
        # A press, one move and a release, as napari delivers them to the drag callback.
        from types import SimpleNamespace

        before = layer.data.copy()
        event = SimpleNamespace(type="mouse_press", position=(10.0, 10.0))
        drag = orbit(layer, event)
        next(drag)
        event.type, event.position = "mouse_move", (20.0, 40.0)
        next(drag)
        event.type = "mouse_release"
        next(drag, None)
        assert feeder.camera.azimuth == -15.0 and feeder.camera.elevation == 20.0, feeder.camera
        assert (layer.data != before).any(), "the orbit changed the rendering"
        if a.screenshot:
            viewer.window.show()
            viewer.screenshot(str(a.screenshot), canvas_only=False)
        viewer.close()
        print("napari layer fed by brickcast:", layer.data.shape)
        return layer.data.shape
    napari.run()


if __name__ == "__main__":
    main()
