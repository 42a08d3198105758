"""Type stubs for brickcast's native module (src/*.rs). Re-exported by ``brickcast``."""

from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Vec3 = Sequence[float]
_Matrix3 = Union[Sequence[Sequence[float]], Sequence[float], npt.ArrayLike]

class Volume:
    """A 3D scalar volume (CT, MR, ...) placed in patient space (LPS, mm). Immutable.

    ``array`` is indexed ``[z, y, x]`` (numpy shape ``(nz, ny, nx)``) whatever
    its memory order; C order is copied in one sweep, any other strides
    (Fortran order, ``arr.T``, stepped slices) by a cache-blocked gather.
    Either way the samples are copied exactly once, into brickcast's 16-bit
    stored samples (2 bytes a voxel); the array is not referenced afterwards.

    Accepted dtypes (as the CLI's ``--raw-type``): uint8, int8, uint16, int16
    (HU exact), uint32, int32, float32, float64 (integral data spanning at
    most 65536 values exact, others quantized to 65536 levels over their
    range; NaN stored as the minimum). Other dtypes raise ``TypeError``; not
    3D, fewer than 2 voxels on an axis, non-finite or non-positive spacing,
    a singular direction raise ``ValueError``.

    ``spacing`` and ``origin`` are (x, y, z); ``direction`` is a 3x3 matrix
    (or 9 numbers, row-major, as SimpleITK's ``GetDirection()``) whose column
    c is the world direction of axis c; default identity. ``modality``
    ("CT", "MR") only steers the default transfer function.
    """

    def __init__(
        self,
        array: npt.ArrayLike,
        spacing: _Vec3 = (1.0, 1.0, 1.0),
        origin: _Vec3 = (0.0, 0.0, 0.0),
        direction: Optional[_Matrix3] = None,
        *,
        modality: Optional[str] = None,
    ) -> None: ...
    @property
    def dims(self) -> Tuple[int, int, int]:
        """Voxel counts (x, y, z)."""
    @property
    def shape(self) -> Tuple[int, int, int]:
        """numpy shape of :attr:`array`: (z, y, x)."""
    @property
    def spacing(self) -> Tuple[float, float, float]:
        """Millimetres between voxel centres along x, y, z."""
    @property
    def origin(self) -> Tuple[float, float, float]:
        """World (LPS mm) position of voxel (0, 0, 0)."""
    @property
    def direction(self) -> npt.NDArray[np.float64]:
        """3x3; column c is the world direction of axis c."""
    @property
    def affine(self) -> npt.NDArray[np.float64]:
        """4x4: world (LPS mm) = affine @ (i, j, k, 1); (i, j, k) index x, y, z, i.e. ``array[k, j, i]``."""
    @property
    def affine_ras(self) -> npt.NDArray[np.float64]:
        """4x4 in nibabel's convention: RAS mm = affine_ras @ (i, j, k, 1) (``affine`` with rows x, y negated).

        (i, j, k) is nibabel's array order (x fastest in the file); ``array`` here is [z, y, x],
        so voxel ``array[k, j, i]`` is at index (i, j, k)."""
    @property
    def dtype(self) -> str:
        """Element type of the source ("int16", "float32", ...)."""
    @property
    def modality(self) -> Optional[str]: ...
    @property
    def value_range(self) -> Tuple[float, float]:
        """(min, max) data value (HU for CT)."""
    @property
    def nbytes(self) -> int:
        """Bytes of the stored samples (2 per voxel)."""
    @property
    def array(self) -> np.ndarray:
        """The data values as a new [z, y, x] C-ordered array.

        dtype: int16 for signed 16-bit (HU), uint8/uint16/int8 where the source was,
        else float32 (float32 sources) or float64, with values as stored (quantized floats).
        """
    def info(self) -> Dict[str, Any]:
        """What ``brickcast info --json`` prints: format, dims, spacing, origin, direction, dtype, value_range, ..."""
    @staticmethod
    def from_vtk(image: Any, **kwargs: Any) -> Volume:
        """A Volume from a 3D ``vtkImageData`` or ``pyvista.ImageData`` (duck-typed, VTK imported lazily).

        Keeps origin (moved to the extent's first point), spacing and direction
        (VTK's world coordinates taken as LPS, nothing flipped); reads the active
        point scalars, else the first one-component point array. Keyword arguments
        go to :class:`Volume` (e.g. ``modality="CT"``).
        """
    def to_pyvista(self, name: str = "values") -> Any:
        """A ``pyvista.ImageData`` with ``.array`` as point data ``name`` (active scalars) and this geometry.

        Raises ``ImportError`` when pyvista is not installed.
        """
    def _repr_png_(self) -> bytes:
        """Jupyter's picture of the volume: ``encode_png(brickcast.render(self, size=(256, 256)))``."""

class TransferFunction:
    """Piecewise-linear colour and opacity over data values (HU for CT). Immutable.

    ``colors``: rows (value, r, g, b), components in [0, 1]; ``opacities``: rows
    (value, alpha); values non-decreasing. Alpha holds over ``unit_distance``
    mm and is corrected for the sample distance (VTK's scalar opacity unit
    distance). Bad points raise ``ValueError`` naming the point.
    """

    def __init__(
        self,
        colors: Union[Sequence[Sequence[float]], npt.ArrayLike],
        opacities: Union[Sequence[Sequence[float]], npt.ArrayLike],
        unit_distance: float = 1.0,
        *,
        gradient_opacities: Optional[Union[Sequence[Sequence[float]], npt.ArrayLike]] = None,
        shading: Optional[bool] = None,
        lighting: Optional[Dict[str, float]] = None,
    ) -> None:
        """``gradient_opacities``: rows (gradient magnitude in value units per mm, factor in
        [0, 1]), multiplied into the opacity (VTK's gradient opacity). ``shading`` and
        ``lighting`` ({"ambient", "diffuse", "specular", "specular_power"}, any subset) are used
        when ``Renderer.render`` leaves them open."""
    @staticmethod
    def from_slicer(text: str, *, name: Optional[str] = None, vp: bool = False) -> TransferFunction:
        """A 3D Slicer volume property: ``.vp.json`` text, ``.vp`` text (``vp=True``), or an MRML
        presets document (``name`` picks one of several). Bad files raise ``ValueError``."""
    def to_slicer_json(self, name: str = "brickcast") -> str:
        """This function as a Slicer ``.vp.json`` document (Slicer's Volume Rendering loads it)."""
    @property
    def gradient_opacities(self) -> List[Tuple[float, float]]: ...
    @property
    def shading(self) -> Optional[bool]: ...
    @property
    def lighting(self) -> Optional[Dict[str, float]]: ...
    @staticmethod
    def preset(
        name: str, *, volume: Optional[Volume] = None, value_range: Optional[Tuple[float, float]] = None
    ) -> TransferFunction:
        """A named preset (``brickcast.presets()``: brickcast's and 3D Slicer's 25, any case, with
        their shading and lighting). ``gray`` and ``mr-ramp`` are relative
        to a value range: pass ``volume=`` or ``value_range=``. Unknown names raise ``ValueError``."""
    @staticmethod
    def from_json(text: str) -> TransferFunction:
        """Parses the CLI's ``--tf`` JSON: {"colors": [[v, r, g, b], ...], "opacities": [[v, a], ...], "unit_distance": 1.0}."""
    def to_json(self) -> str: ...
    @property
    def colors(self) -> List[Tuple[float, float, float, float]]: ...
    @property
    def opacities(self) -> List[Tuple[float, float]]: ...
    @property
    def unit_distance(self) -> float: ...
    @property
    def revision(self) -> int:
        """Unique per transfer function; caches key on it."""

class Camera:
    """View parameters with VTK's meanings (degrees), validated when set.

    The default camera faces the patient's anterior, head up (patient right on
    the image's left), framed on the volume. ``azimuth`` turns about view-up,
    ``elevation`` about the right axis (positive looks from above), ``roll``
    about the view direction; ``zoom`` > 1 magnifies; ``projection`` is
    "ortho" or "perspective" (``view_angle``, ``dolly``: perspective). ``pan``
    shifts in the image plane (half image heights); ``orientation``, a 3x3
    rotation, replaces azimuth/elevation/roll (trackball viewers).

    ``position``, ``focal_point`` and ``view_up`` (world mm in ``space``, "lps" or
    "ras") place the camera as ``vtkCamera`` does instead of the angles: a
    perspective eye sits at ``position``; an orthographic camera takes only the
    direction from it. The image is centred on ``focal_point``; ``view_up``
    defaults to head up (0, 0, 1) and is made orthogonal to the view.
    """

    azimuth: float
    elevation: float
    roll: float
    zoom: float
    projection: str
    view_angle: float
    dolly: float
    pan: Tuple[float, float]
    orientation: Optional[List[List[float]]]
    def __init__(
        self,
        azimuth: float = 0.0,
        elevation: float = 0.0,
        roll: float = 0.0,
        zoom: float = 1.0,
        projection: str = "ortho",
        *,
        view_angle: float = 30.0,
        dolly: float = 1.0,
        pan: Tuple[float, float] = (0.0, 0.0),
        orientation: Optional[_Matrix3] = None,
        position: Optional[_Vec3] = None,
        focal_point: Optional[_Vec3] = None,
        view_up: Optional[_Vec3] = None,
        space: str = "lps",
    ) -> None: ...
    @staticmethod
    def from_vtk(camera: Any, *, space: str = "lps") -> Camera:
        """The camera of a ``vtkCamera`` (or a PyVista ``plotter.camera``): position, focal point,
        view-up, parallel projection and view angle."""
    @staticmethod
    def from_camera_position(camera_position: Sequence[_Vec3], *, projection: str = "ortho", space: str = "lps") -> Camera:
        """PyVista's ``plotter.camera_position``: ``[(position), (focal_point), (view_up)]``."""
    @property
    def camera_position(self) -> Optional[Tuple[Tuple[float, float, float], Tuple[float, float, float], Tuple[float, float, float]]]:
        """(position, focal_point, view_up) in LPS for a camera given so, else None."""
    def orbited(self, degrees: float) -> Camera:
        """A copy turned ``degrees`` about view-up (one turntable step): azimuth added, or for a
        camera by position, the position turned about the focal point (``vtkCamera.Azimuth``)."""

class Renderer:
    """Renders volumes to numpy images on a persistent thread pool.

    Holds the bricked copy of the last :class:`Volume` rendered (keyed on the
    object, which is immutable): rendering it again, with any transfer
    function or camera, does not re-brick. ``threads`` (physical cores) and
    ``smt`` (threads per core) default to the detected ones (or
    ``BRICKCAST_THREADS`` / ``BRICKCAST_SMT``); ``brick`` is a power of two or
    three (x, y, z); ``layout`` "bricked" or "linear"; ``traversal`` "block" or "ray".
    """

    def __init__(
        self,
        threads: Optional[int] = None,
        smt: Optional[int] = None,
        brick: Union[int, Tuple[int, int, int]] = 32,
        *,
        layout: str = "bricked",
        traversal: str = "block",
    ) -> None: ...
    def render(
        self,
        volume: Volume,
        tf: Union[TransferFunction, str, None] = None,
        camera: Union[Camera, Sequence[_Vec3], None] = None,
        *,
        size: Tuple[int, int] = (512, 512),
        mode: Optional[str] = None,
        shading: Optional[bool] = None,
        background: Union[_Vec3, str, None] = None,
        transparent: bool = False,
        dtype: str = "uint8",
        sample_distance: Optional[float] = None,
        gradient: str = "central",
        interpolation: str = "linear",
        ert: float = 0.99,
        jitter: bool = True,
        crop: Optional[Sequence[float]] = None,
        clip: Optional[Sequence[float]] = None,
        accel: Union[str, Dict[str, Any], None] = None,
        quality: str = "exact",
        space: str = "lps",
        blending: Optional[str] = None,
        shade: Optional[bool] = None,
        ambient: Optional[float] = None,
        diffuse: Optional[float] = None,
        specular: Optional[float] = None,
        specular_power: Optional[float] = None,
        labels: Optional[Labels] = None,
        label_table: Union[Dict[Any, Dict[str, Any]], str, None] = None,
        label_mode: str = "fused",
    ) -> np.ndarray:
        """Renders one frame, with the GIL released; returns (height, width, 4).

        * ``tf``: a TransferFunction, a preset name (over this volume's range), or
          None for the CLI's default (bone / ct-gray for CT-like data, mr-ramp / gray otherwise).
        * ``size``: (width, height), each 1..16384.
        * ``shading``, ``ambient``, ``diffuse``, ``specular``, ``specular_power``: None takes the
          transfer function's (Slicer's presets carry shading and lighting), else on and
          brickcast's lighting (0.25, 0.75, 0.3, 24); as the CLI's ``--shading --ambient …``.
        * ``camera``: a Camera, or PyVista's ``camera_position`` ``[(position), (focal_point), (view_up)]``
          (orthographic, in ``space``).
        * ``mode``: "composite" (default), "mip" (or "maximum"), "minip" (or "minimum") or "average";
          ``blending=`` is an alias (PyVista's word), ``shade=`` one of ``shading=``.
          Giving both names with different values is a ``ValueError``.
        * ``background``: RGB in [0, 1] (default black) under an opaque uint8 image: then
          ``image[..., :3]`` is exactly what ``brickcast render`` writes to PNG.
        * ``background="transparent"`` or ``transparent=True``: uint8 RGBA with the accumulated
          opacity as alpha (straight colour), as ``brickcast render --background transparent``.
        * ``dtype="float32"``: the renderer's premultiplied RGBA, unclamped by 8-bit rounding.
        * ``sample_distance`` (mm; default half the smallest spacing), ``gradient``
          ("central" or "sobel"), ``ert`` (early ray termination, 1 = off), ``jitter``,
          ``crop`` (x0, y0, z0, x1, y1, z1 world mm), ``clip`` (px, py, pz, nx, ny, nz: the side
          the normal points to is kept): as the CLI's flags, in ``space``: "lps" (DICOM, ITK, the
          default) or "ras" (3D Slicer, nibabel; a box is re-sorted after the flip).
        * ``accel``: the §5 acceleration structures, "all" (default, as the CLI) or "none", or a dict
          of switches, the others as in "all": ``{"skip_blocks", "skip_octree", "invisibility_cache",
          "entry_points": bool, "gradient_cache": "none" | "cell" | "block"}``. Images are the same
          either way (the structures only skip work); only the time changes.
        * ``quality``: "exact" (default; point samples every ``sample_distance``, the reference
          image bit for bit) or "high" (pre-integrated segments, as the CLI's ``--quality high``;
          experimental: closer on thin transfer-function bands, slower today).
        * ``labels``: a :class:`Labels` drawn with the volume (composite only), as the CLI's
          ``--labels``; ``label_table``: this frame's edits of its table (as
          :meth:`Labels.edit`); ``label_mode``: "fused" (label surfaces inside the CT's
          rendering, the default), "alone" (label surfaces only) or "colorize" (the CT's
          opacity in the labels' colours).

        Bad values raise ``ValueError``; a wrong argument type ``TypeError``.
        """
    def clear(self) -> None:
        """Frees the bricked copy (rebuilt by the next render)."""
    @property
    def threads(self) -> int: ...
    @property
    def smt(self) -> int: ...
    def stats(self) -> Dict[str, Any]:
        """brickings, label_scenes, frames, cached_volume, layout_bytes, threads, smt, last_brick_ms,
        last_render_ms, last_convert_ms, last_samples."""

class Labels:
    """A label map (organs, structures) in patient space, on its own grid, with a
    name, colour, opacity and visibility per label. Immutable.

    ``array``: whole numbers 0..65535 (0 is background), indexed ``[z, y, x]`` as a
    Volume's, or ``[layer, z, y, x]`` for overlapping segments; any integer or bool
    dtype (others raise ``TypeError``, values out of range ``ValueError``).
    ``spacing``, ``origin``, ``direction`` as for :class:`Volume`, or ``like=volume``
    to take a volume's grid. The grid need not be the volume's: each sample is
    looked up through the two grids' patient-space placement, never resampled.
    ``table``: edits as :meth:`edit` takes them. Labels without edits get a
    stable palette colour and the name "label N".
    """

    def __init__(
        self,
        array: npt.ArrayLike,
        spacing: Optional[_Vec3] = None,
        origin: Optional[_Vec3] = None,
        direction: Optional[_Matrix3] = None,
        *,
        like: Optional[Volume] = None,
        table: Union[Dict[Any, Dict[str, Any]], str, None] = None,
    ) -> None: ...
    def edit(self, edits: Union[Dict[Any, Dict[str, Any]], str]) -> Labels:
        """A new Labels sharing these voxels, with ``edits`` applied to the table:
        ``{value or name or "*": {"name": str, "color": (r, g, b), "opacity": a,
        "visible": bool}}``, every field optional, colours in [0, 1] or 0-255; the
        CLI's ``--label-colors`` JSON. Unknown labels or fields raise ``ValueError``."""
    @property
    def table(self) -> Dict[int, Dict[str, Any]]:
        """``{value: {"name", "color", "opacity", "visible"}}`` (a copy)."""
    def info(self) -> List[Dict[str, Any]]:
        """One dict per label: value, name, color, opacity, visible, voxels, ml."""
    @property
    def dims(self) -> Tuple[int, int, int]: ...
    @property
    def layers(self) -> int: ...
    @property
    def spacing(self) -> Tuple[float, float, float]: ...
    @property
    def origin(self) -> Tuple[float, float, float]: ...
    @property
    def format(self) -> str: ...
    @property
    def notes(self) -> List[str]: ...
    def __len__(self) -> int: ...

def load_labels(
    path: Union[str, os.PathLike],
    *,
    colors: Optional[Sequence[Union[str, os.PathLike]]] = None,
) -> Labels:
    """Loads a label map: a Slicer ``.seg.nrrd`` (segment names, colours, layers) or any
    volume of whole-number labels (a TotalSegmentator NIfTI mask, NRRD, MetaImage, ...).
    ``colors``: files applied in order, as the CLI's ``--label-colors``: JSON edits, or a
    class list (CSV ``value,name[,r,g,b[,a]]``, a Slicer colour table, an ITK-SNAP label
    description)."""

def load(
    path: Union[str, os.PathLike],
    *,
    series: Optional[str] = None,
    frame: Optional[int] = None,
    raw_dims: Optional[Tuple[int, int, int]] = None,
    raw_type: Optional[str] = None,
    raw_endian: str = "little",
    raw_spacing: Optional[_Vec3] = None,
    raw_offset: int = 0,
    nifti_transform: str = "itk",
    level: Optional[int] = None,
    memory_budget: Optional[Union[int, str]] = None,
) -> Volume:
    """Loads any input the CLI opens: NRRD, NIfTI, MetaImage, VTK .vti, an OME-Zarr store (a folder, or
    an ``http(s)://`` URL given as a ``str``: ``pathlib.Path`` would fold its ``//``), a DICOM
    file or series directory (``series``: SeriesInstanceUID), raw with ``raw_*``; ``frame`` picks one
    volume of 4D data; ``nifti_transform`` picks a NIfTI file's sform or qform by ITK's rule
    ("itk", the default: where SimpleITK and 3D Slicer place it) or nibabel's ("nibabel": the
    sform whenever sform_code > 0). For an OME-Zarr store, ``level`` picks a pyramid level
    (0 = full resolution) and ``memory_budget`` (bytes, or a size such as ``"2GiB"``) loads the
    finest level that renders within it. Missing files raise ``FileNotFoundError``; bad contents,
    and a store that cannot be fetched over HTTP, ``ValueError``."""

def phantom(size: Tuple[int, int, int] = (256, 256, 256)) -> Volume:
    """The CLI's built-in procedural CT phantom (HU), size (x, y, z)."""

def presets_dict() -> Dict[str, str]: ...
def encode_png(image: npt.NDArray[np.uint8]) -> bytes:
    """PNG bytes of an 8-bit (height, width, 3 or 4) image."""
