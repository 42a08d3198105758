# %% [markdown]
# # brickcast in Jupyter
#
# Cells for a notebook (`# %%` markers: open with Jupyter's jupytext, VS Code
# or PyCharm, or paste the cells). A rendering is a numpy array; `show`
# wraps it in `IPython.display.Image` (PNG from brickcast, no Pillow or
# matplotlib needed). The last cell adds sliders when ipywidgets is installed.
# As a script (`python 04_jupyter.py --small`) it renders and writes the PNG.

# %%
import sys

import brickcast


def show(rgba):
    """Displays an (H, W, 3|4) uint8 rendering inline."""
    from IPython.display import Image

    return Image(data=brickcast.encode_png(rgba))


small = "--small" in sys.argv
vol = brickcast.phantom((32,) * 3 if small else (192,) * 3)
renderer = brickcast.Renderer()
size = (48, 48) if small else (400, 400)

# %%
img = show(renderer.render(vol, "bone", brickcast.Camera(azimuth=30, elevation=15), size=size))
img  # noqa: B018 (a notebook cell's value is displayed)

# %%
def interactive(volume, size=(400, 400)):
    """Azimuth/elevation sliders and a preset menu (needs ipywidgets)."""
    import ipywidgets as w

    def draw(azimuth=0.0, elevation=15.0, preset="bone"):
        cam = brickcast.Camera(azimuth=azimuth, elevation=elevation)
        return show(renderer.render(volume, preset, cam, size=size))

    return w.interact(draw, azimuth=(-180.0, 180.0, 5.0), elevation=(-89.0, 89.0, 5.0), preset=list(brickcast.presets()))


if "ipykernel" in sys.modules:
    interactive(vol)

# %%
if __name__ == "__main__" and "ipykernel" not in sys.modules:
    with open("jupyter.png", "wb") as f:
        f.write(img.data)
    print("wrote jupyter.png")
