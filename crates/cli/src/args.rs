//! Command-line arguments (clap derive) and their parsers.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// brickcast — fast CPU direct volume rendering of large CT/MRI volumes.
#[derive(Parser, Debug)]
#[command(name = "brickcast", version, about, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a volume (or the built-in phantom) to a PNG image.
    Render(RenderArgs),
    /// Print what was loaded: format, dims, spacing, origin, direction, value range.
    Info(InfoArgs),
    /// Write the procedural CT phantom to a NRRD file.
    Phantom(PhantomArgs),
    /// List the transfer-function presets (brickcast's and 3D Slicer's), or export one.
    Presets(PresetsArgs),
    /// Convert any input brickcast reads to .vti (VTK ImageData), .nrrd or .ome.zarr (OME-Zarr 0.5), by the output's extension.
    Convert(ConvertArgs),
    /// Render an orbit of frames and report timings (accepts every `render` option).
    Bench(BenchArgs),
    /// Render a turntable or keyframed camera path to a movie (.mp4, .webm, .gif; ffmpeg) or numbered PNGs (accepts every `render` option).
    Orbit(OrbitArgs),
    /// Interactive viewer in the browser: serves the volume on http://127.0.0.1:8432/.
    View(ViewerArgs),
}

/// Where the volume comes from.
#[derive(Args, Debug, Clone, Default)]
pub struct InputArgs {
    /// Input file, DICOM directory or OME-Zarr store (.nrrd, .nhdr, .nii, .nii.gz, .mhd, .mha, .vti, .ome.zarr, raw with --raw-*). Without it: the built-in CT phantom.
    pub input: Option<PathBuf>,
    /// Size of the built-in phantom when no input is given.
    #[arg(long, value_name = "X,Y,Z", default_value = "256,256,256", value_parser = parse_dims)]
    pub phantom_size: [usize; 3],
    /// Raw input: dimensions.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_dims)]
    pub raw_dims: Option<[usize; 3]>,
    /// Raw input: element type (uint8, int8, uint16, int16, uint32, int32, float32, float64).
    #[arg(long, value_name = "TYPE")]
    pub raw_type: Option<String>,
    /// Raw input: byte order.
    #[arg(long, value_enum, default_value_t = EndianArg::Little)]
    pub raw_endian: EndianArg,
    /// Raw input: voxel spacing in mm.
    #[arg(long, value_name = "X,Y,Z", default_value = "1,1,1", value_parser = parse_vec3)]
    pub raw_spacing: [f64; 3],
    /// Raw input: bytes to skip before the data.
    #[arg(long, value_name = "BYTES", default_value_t = 0)]
    pub raw_offset: u64,
    /// DICOM: SeriesInstanceUID to load when a folder holds several series.
    #[arg(long, value_name = "UID")]
    pub series: Option<String>,
    /// 4D input: which volume to load (0-based).
    #[arg(long, value_name = "N")]
    pub frame: Option<usize>,
    /// OME-Zarr: which pyramid level to load (0 = full resolution; `brickcast info` lists them).
    #[arg(long, value_name = "N")]
    pub level: Option<usize>,
    /// OME-Zarr: load the finest pyramid level that renders within SIZE of memory (e.g. 2GiB, 512MiB; about 5 bytes a voxel).
    #[arg(long, value_name = "SIZE", value_parser = brickcast_io::parse_bytes)]
    pub memory_budget: Option<u64>,
    /// Refuse an input loaded with warnings (e.g. DICOM files of the series folder that could not be read).
    #[arg(long)]
    pub strict: bool,
    /// NIfTI: who picks between sform and qform: itk (SimpleITK, 3D Slicer) or nibabel (the sform whenever sform_code > 0).
    #[arg(long, value_name = "RULE", default_value = "itk")]
    pub nifti_transform: brickcast_io::NiftiTransform,
}

#[derive(ValueEnum, Clone, Copy, Debug, Default)]
pub enum EndianArg {
    #[default]
    Little,
    Big,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnOff {
    On,
    Off,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutArg {
    Linear,
    Bricked,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RendererArg {
    Reference,
    Fast,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccelArg {
    None,
    All,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradientCacheArg {
    None,
    Cell,
    Block,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TraversalArg {
    Block,
    Ray,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradientArg {
    Central,
    Sobel,
}

/// Everything that shapes an image (shared by `render` and `bench`).
#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// Image size, each side up to 16384 (the viewer allows 4096: it renders for several clients at once).
    #[arg(long, value_name = "WxH", default_value = "512x512", value_parser = parse_size)]
    pub size: (usize, usize),
    /// Transfer-function preset, any case: brickcast's (bone, skin, vessels, soft-tissue, lung, ct-gray, gray, mr-ramp) or 3D Slicer's 25 (CT-AAA, CT-Bone, CT-Cardiac3, MR-Default, …); `brickcast presets` lists them. With an MRML --tf file: which of its volume properties.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<String>,
    /// Transfer function from a file: brickcast's JSON (`{"colors": [[v,r,g,b],...], "opacities": [[v,a],...]}`, optionally `gradient_opacities`, `shading`, `lighting`), a Slicer `.vp.json` or `.vp`, or an MRML file of Slicer presets (`presets.xml`; pick one with --preset).
    #[arg(long, value_name = "FILE")]
    pub tf: Option<PathBuf>,
    /// How samples combine along a ray: composite, mip (or maximum), minip (or minimum), average.
    #[arg(long, value_name = "MODE", default_value = "composite")]
    pub mode: brickcast_core::BlendMode,
    /// ortho (or orthographic), perspective.
    #[arg(long, value_name = "PROJECTION", default_value = "ortho")]
    pub projection: brickcast_core::Projection,
    /// Rotation about the view-up axis, degrees (VTK Azimuth).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub azimuth: f64,
    /// Rotation about the right axis, degrees; positive looks from above (VTK Elevation).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub elevation: f64,
    /// Rotation about the viewing direction, degrees (VTK Roll).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub roll: f64,
    /// Magnification (> 1 zooms in).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub zoom: f64,
    /// Distance between samples along a ray, mm (default: half the smallest voxel spacing).
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub sample_distance: Option<f64>,
    /// Image quality: exact (point samples every --sample-distance, the reference image bit for bit) or high (experimental, issue 13: pre-integrated segments between the samples; closer on thin transfer-function bands, slower for now).
    #[arg(long, value_name = "Q", default_value = "exact")]
    pub quality: brickcast_core::Quality,
    /// Gradient shading (default: as the transfer function says, e.g. off for Slicer's CT-Soft-Tissue; else on).
    #[arg(long, value_enum)]
    pub shading: Option<OnOff>,
    /// Ambient lighting coefficient (default: the transfer function's, else 0.25).
    #[arg(long, value_name = "K")]
    pub ambient: Option<f32>,
    /// Diffuse lighting coefficient (default: the transfer function's, else 0.75).
    #[arg(long, value_name = "K")]
    pub diffuse: Option<f32>,
    /// Specular lighting coefficient (default: the transfer function's, else 0.3).
    #[arg(long, value_name = "K")]
    pub specular: Option<f32>,
    /// Specular power (default: the transfer function's, else 24).
    #[arg(long, value_name = "P")]
    pub specular_power: Option<f32>,
    /// Per-pixel jitter of the sample positions (against wood-grain rings).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub jitter: OnOff,
    /// Gradient estimator for shading.
    #[arg(long, value_enum, default_value_t = GradientArg::Central)]
    pub gradient: GradientArg,
    /// Sampling between voxels: linear (trilinear) or nearest (true voxels, as VTK's nearest interpolation).
    #[arg(long, value_name = "MODE", default_value = "linear")]
    pub interpolation: brickcast_core::interpolate::Interpolation,
    /// Early ray termination threshold in (0, 1]; 1 switches it off.
    #[arg(long, value_name = "THRESHOLD", default_value_t = 0.99, allow_hyphen_values = true)]
    pub ert: f32,
    /// Sample layout of the fast renderer.
    #[arg(long, value_enum, default_value_t = LayoutArg::Bricked)]
    pub layout: LayoutArg,
    /// Brick dimensions (powers of two): N or NxNxN; each clamped to the volume's extent rounded up to a power of two.
    #[arg(long, value_name = "N|NxNxN", default_value = "32", value_parser = parse_brick)]
    pub brick: [usize; 3],
    /// Which renderer: the reference raycaster (the specification) or the fast one.
    #[arg(long, value_enum, default_value_t = RendererArg::Fast)]
    pub renderer: RendererArg,
    /// Patient space of --crop, --clip and the camera flags: lps (DICOM, ITK; brickcast's world) or ras (3D Slicer, nibabel).
    #[arg(long, value_name = "SPACE", default_value = "lps")]
    pub space: brickcast_core::space::Space,
    /// Crop box in world mm (in --space): X0,Y0,Z0,X1,Y1,Z1.
    #[arg(long, value_name = "X0,Y0,Z0,X1,Y1,Z1", value_parser = parse_crop, allow_hyphen_values = true)]
    pub crop: Option<[[f64; 3]; 2]>,
    /// Clip plane in world mm (in --space): point and normal PX,PY,PZ,NX,NY,NZ; the side the normal points to is kept.
    #[arg(long, value_name = "PX,PY,PZ,NX,NY,NZ", value_parser = parse_six, allow_hyphen_values = true)]
    pub clip: Option<[[f64; 3]; 2]>,
    /// Moves the camera towards the focal point (VTK Dolly); > ~1.5 flies a perspective camera into the volume.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub dolly: f64,
    /// Camera position in world mm (in --space), as VTK's SetPosition; with --focal-point, replaces azimuth/elevation/roll/dolly.
    /// Perspective: the eye; ortho: only the viewing direction.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point, allow_hyphen_values = true, requires = "focal_point",
        conflicts_with_all = ["azimuth", "elevation", "roll", "dolly"])]
    pub camera_position: Option<[f64; 3]>,
    /// The point the camera looks at (world mm, in --space): the centre of the image.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point, allow_hyphen_values = true, requires = "camera_position")]
    pub focal_point: Option<[f64; 3]>,
    /// Up direction of the image (in --space; default 0,0,1, head up), as VTK's SetViewUp.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point, allow_hyphen_values = true, requires = "camera_position")]
    pub view_up: Option<[f64; 3]>,
    /// Physical cores to render on (default: detected).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Threads per core that share a block (SMT; default: detected).
    #[arg(long, value_name = "K")]
    pub smt: Option<usize>,
    /// Kernel level for block-wise marching: scalar, portable, avx2, avx512 (default: the best this CPU has, or BRICKCAST_ISA). Every level gives the same image.
    #[arg(long, value_name = "LEVEL")]
    pub isa: Option<brickcast_core::simd::Isa>,
    /// Ray scheduling of the fast renderer: block-wise (§3.3, bricked layout) or ray by ray.
    #[arg(long, value_enum, default_value_t = TraversalArg::Block)]
    pub traversal: TraversalArg,
    /// Acceleration structures of §5, all or none (the individual switches below refine it).
    #[arg(long, value_enum, default_value_t = AccelArg::All)]
    pub accel: AccelArg,
    /// Jump over fully transparent blocks (default: as --accel).
    #[arg(long, value_enum)]
    pub skip_blocks: Option<OnOff>,
    /// Jump over transparent min-max octree nodes (default: as --accel).
    #[arg(long, value_enum)]
    pub skip_octree: Option<OnOff>,
    /// Cell invisibility cache (default: as --accel). Used by the scalar kernel; the SIMD kernels leave it out (it measured slower there).
    #[arg(long, value_enum)]
    pub invisibility_cache: Option<OnOff>,
    /// Entry-point buffer for orthographic views (default: as --accel).
    #[arg(long, value_enum)]
    pub entry_points: Option<OnOff>,
    /// Gradient cache (default: block with --accel all, none with --accel none).
    #[arg(long, value_enum)]
    pub gradient_cache: Option<GradientCacheArg>,
    /// Background colour, components in [0, 1], or `transparent`: RGBA with the accumulated opacity as alpha.
    #[arg(long, value_name = "R,G,B|transparent", default_value = "0,0,0", value_parser = parse_background)]
    pub background: BackgroundArg,
}

/// `--background`: a colour, or none (alpha).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BackgroundArg {
    Color([f64; 3]),
    Transparent,
}

impl BackgroundArg {
    pub fn to_core(self) -> brickcast_core::Background {
        match self {
            BackgroundArg::Color(c) => brickcast_core::Background::Opaque(c.map(|x| x as f32)),
            BackgroundArg::Transparent => brickcast_core::Background::Transparent,
        }
    }
}

/// `--bit-depth` of PNG output.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BitDepthArg {
    #[default]
    #[value(name = "8")]
    Eight,
    /// 16 bits per channel from the float image (for measurement): each value rounds to the 8-bit one (v / 257).
    #[value(name = "16")]
    Sixteen,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Output PNG. Never an input file; a symlink is followed, a device (/dev/null) written through.
    #[arg(short, long, value_name = "OUT.png", default_value = "brickcast.png")]
    pub output: PathBuf,
    /// Write the output even when its name does not end in .png.
    #[arg(long)]
    pub force: bool,
    /// Print every sample of the ray through pixel X,Y (0,0 = top left).
    #[arg(long, value_name = "X,Y", value_parser = parse_pixel)]
    pub debug_pixel: Option<(usize, usize)>,
    /// Bits per channel of the PNG.
    #[arg(long, value_enum, value_name = "8|16", default_value_t = BitDepthArg::Eight)]
    pub bit_depth: BitDepthArg,
    #[command(flatten)]
    pub labels: LabelArgs,
}

/// Label maps (segmentations) drawn with the volume.
#[derive(Args, Debug)]
pub struct LabelArgs {
    /// Label map in patient space, on any grid: a Slicer .seg.nrrd (segment names, colours, layers) or any volume of whole-number labels (a TotalSegmentator NIfTI mask, NRRD, MetaImage, ...).
    #[arg(long, value_name = "FILE")]
    pub labels: Option<PathBuf>,
    /// How labels meet the CT: alone (label surfaces only), fused (surfaces inside the CT's volume rendering), colorize (the CT's opacity in the labels' colours).
    #[arg(long, value_name = "MODE", default_value = "fused", requires = "labels")]
    pub label_mode: brickcast_core::labels::LabelMode,
    /// Label names, colours, opacities and visibility, applied in order (repeatable): JSON edits `{"<value or name>": {"name": "liver", "color": [r, g, b], "opacity": a, "visible": true}, ...}` (`"*"` sets every label), or a class list: CSV `value,name[,r,g,b[,a]]` (a TotalSegmentator class map), a Slicer colour table or an ITK-SNAP label description.
    #[arg(long, value_name = "FILE", requires = "labels")]
    pub label_colors: Vec<PathBuf>,
}

#[derive(Args, Debug)]
#[command(group = clap::ArgGroup::new("sink").required(true).args(["output", "frames_dir"]))]
pub struct OrbitArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub labels: LabelArgs,
    /// Output movie: .mp4 (H.264), .webm (VP9) or .gif, encoded by ffmpeg. Never an input file.
    #[arg(short, long, value_name = "OUT.mp4|.webm|.gif")]
    pub output: Option<PathBuf>,
    /// Write numbered PNGs (frame-00000.png, ...) into DIR instead of a movie (needs no encoder; made if missing).
    #[arg(long, value_name = "DIR")]
    pub frames_dir: Option<PathBuf>,
    /// Frames (default 72 for the turntable; with --camera-path, up to its last keyframe).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100000))]
    pub frames: Option<u32>,
    /// Frames per second of the movie.
    #[arg(long, default_value_t = 24, value_parser = clap::value_parser!(u32).range(1..=240))]
    pub fps: u32,
    /// Keyframed camera path instead of the turntable: a JSON list of
    /// `{"frame": 0, "azimuth": .., "elevation": .., "roll": .., "zoom": .., "dolly": .., "pan": [x, y]}`,
    /// fields optional, interpolated linearly as given (0 to 720 spins twice).
    #[arg(long, value_name = "FILE.json")]
    pub camera_path: Option<PathBuf>,
    /// Bits per channel of the PNGs of --frames-dir (movies are 8-bit).
    #[arg(long, value_enum, value_name = "8|16", default_value_t = BitDepthArg::Eight)]
    pub bit_depth: BitDepthArg,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Give every other frame a new transfer function (same points, new revision) and report both medians.
    #[arg(long)]
    pub tf_change: bool,
    /// Frames in the orbit (azimuth steps of 360°/N), after one warm-up frame.
    #[arg(long, default_value_t = 24, value_parser = clap::value_parser!(u32).range(1..=100000))]
    pub frames: u32,
    /// Time every kernel level this CPU supports (scalar, portable, avx2, avx512), frames interleaved
    /// level by level so that load changes hit all alike; checks that they render identical images.
    #[arg(long, conflicts_with = "tf_change")]
    pub compare_isa: bool,
    /// Also measure the first frame's error against a converged image (the same view rendered
    /// exactly at one eighth of the sample distance, without early ray termination): RMSE over
    /// 8-bit RGB, SSIM, largest difference.
    #[arg(long, conflicts_with = "compare_isa")]
    pub error: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Patient space of the printed origin, direction and bounds: lps (DICOM, ITK) or ras (3D Slicer, nibabel).
    #[arg(long, value_name = "SPACE", default_value = "lps")]
    pub space: brickcast_core::space::Space,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also list the labels of this label map: value, name, colour, voxels and volume in mL.
    #[arg(long, value_name = "FILE")]
    pub labels: Option<PathBuf>,
    /// Names and colours for the listed labels, as `render --label-colors` (repeatable).
    #[arg(long, value_name = "FILE", requires = "labels")]
    pub label_colors: Vec<PathBuf>,
}

#[derive(Args, Debug)]
pub struct ViewerArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 8432)]
    pub port: u16,
    /// Address to listen on. Anything but loopback lets others on the network reach the viewer: a token is then required (printed in the URL).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1", value_parser = parse_host)]
    pub host: std::net::IpAddr,
    /// Read the access token from FILE (or set BRICKCAST_TOKEN). Without either, a random one off loopback.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["token", "no_token"])]
    pub token_file: Option<PathBuf>,
    /// The access token itself. Other users of this machine can read it from the process list: prefer --token-file.
    #[arg(long, value_name = "TOKEN", conflicts_with = "no_token")]
    pub token: Option<String>,
    /// Serve off loopback without a token: anyone who can reach the port sees the volume.
    #[arg(long)]
    pub no_token: bool,
    /// Print the URL but do not open a browser.
    #[arg(long)]
    pub no_browser: bool,
    /// JPEG quality of the streamed frames (stills are PNG).
    #[arg(long, value_name = "1-100", default_value_t = 85, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg_quality: u8,
    // A label map shown with the volume: the page gets a label panel and a hover readout.
    #[command(flatten)]
    pub labels: LabelArgs,
}

#[derive(Args, Debug)]
pub struct PresetsArgs {
    /// Print them as JSON: name, origin, description and the transfer function (with shading and lighting).
    #[arg(long)]
    pub json: bool,
    /// Write this preset as a transfer-function file instead (`--tf` reads it back): brickcast JSON, or Slicer `.vp.json` when OUTPUT ends in .vp.json.
    #[arg(long, value_name = "NAME", requires = "output")]
    pub export: Option<String>,
    /// Output file of --export.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct PhantomArgs {
    /// Output NRRD file.
    #[arg(short, long, value_name = "FILE.nrrd")]
    pub output: PathBuf,
    /// Write the output even when its name does not end in .nrrd.
    #[arg(long)]
    pub force: bool,
    /// Phantom dimensions.
    #[arg(long, value_name = "X,Y,Z", default_value = "256,256,256", value_parser = parse_dims)]
    pub size: [usize; 3],
}

#[derive(Args, Debug)]
pub struct ConvertArgs {
    #[command(flatten)]
    pub input: InputArgs,
    /// Output: .vti (VTK XML ImageData, zlib), .nrrd (gzip) or .ome.zarr / .zarr (OME-Zarr 0.5 on Zarr v3, zstd, multiscale), chosen by its extension or --format.
    #[arg(short, long, value_name = "FILE.vti")]
    pub output: PathBuf,
    /// OME-Zarr: chunk edge in voxels (brickcast's brick edge).
    #[arg(long, value_name = "N", default_value_t = 32)]
    pub chunk: usize,
    /// Output format, for a name whose extension says neither (needs --force).
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// Write the output even when its name does not end in the format's extension.
    #[arg(long)]
    pub force: bool,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormatArg {
    Vti,
    Nrrd,
    OmeZarr,
}

fn parse_list<T: std::str::FromStr>(s: &str, sep: char, n: usize, what: &str) -> Result<Vec<T>, String> {
    let parts: Vec<&str> = s.split(sep).map(str::trim).collect();
    if parts.len() != n {
        return Err(format!("expected {n} {what} separated by '{sep}', got '{s}'"));
    }
    parts
        .iter()
        .map(|p| p.parse::<T>().map_err(|_| format!("'{p}' is not a valid {what}")))
        .collect()
}

pub fn parse_dims(s: &str) -> Result<[usize; 3], String> {
    let v: Vec<usize> = parse_list(s, ',', 3, "integers")?;
    let d = [v[0], v[1], v[2]];
    brickcast_core::volume::check_dims(d).map_err(|e| e.to_string())?;
    Ok(d)
}

pub fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = parse_list(s, ',', 3, "numbers")?;
    if v.iter().any(|x| !x.is_finite() || *x <= 0.0) {
        return Err(format!("'{s}': each value must be finite and > 0"));
    }
    Ok([v[0], v[1], v[2]])
}

pub fn parse_color(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = parse_list(s, ',', 3, "numbers")?;
    if v.iter().any(|x| !(0.0..=1.0).contains(x)) {
        return Err(format!("'{s}': colour components must be in [0, 1]"));
    }
    Ok([v[0], v[1], v[2]])
}

pub fn parse_background(s: &str) -> Result<BackgroundArg, String> {
    if s.trim().eq_ignore_ascii_case("transparent") {
        return Ok(BackgroundArg::Transparent);
    }
    parse_color(s)
        .map(BackgroundArg::Color)
        .map_err(|e| format!("{e} (or 'transparent')"))
}

pub fn parse_six(s: &str) -> Result<[[f64; 3]; 2], String> {
    let v: Vec<f64> = parse_list(s, ',', 6, "numbers")?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(format!("'{s}': values must be finite"));
    }
    Ok([[v[0], v[1], v[2]], [v[3], v[4], v[5]]])
}

pub fn parse_point(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = parse_list(s, ',', 3, "numbers")?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(format!("'{s}': values must be finite"));
    }
    Ok([v[0], v[1], v[2]])
}

pub fn parse_crop(s: &str) -> Result<[[f64; 3]; 2], String> {
    let b = parse_six(s)?;
    if (0..3).any(|a| b[0][a] >= b[1][a]) {
        return Err(format!("'{s}': the crop box needs X0 < X1, Y0 < Y1, Z0 < Z1"));
    }
    Ok(b)
}

pub fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let v: Vec<usize> = parse_list(&s.to_lowercase(), 'x', 2, "integers")?;
    let max = brickcast_core::render::MAX_IMAGE_EDGE;
    if v.iter().any(|&x| x == 0 || x > max) {
        return Err(format!("'{s}': each side must be 1..={max}"));
    }
    Ok((v[0], v[1]))
}

pub fn parse_host(s: &str) -> Result<std::net::IpAddr, String> {
    if s.eq_ignore_ascii_case("localhost") {
        return Ok(std::net::IpAddr::from([127, 0, 0, 1]));
    }
    s.parse()
        .map_err(|_| format!("'{s}' is not an IP address (e.g. 127.0.0.1, ::1, 0.0.0.0)"))
}

pub fn parse_pixel(s: &str) -> Result<(usize, usize), String> {
    let v: Vec<usize> = parse_list(s, ',', 2, "integers")?;
    Ok((v[0], v[1]))
}

pub fn parse_brick(s: &str) -> Result<[usize; 3], String> {
    let s = s.to_lowercase();
    let v: Vec<usize> = if s.contains('x') {
        parse_list(&s, 'x', 3, "integers")?
    } else {
        let n: usize = s.trim().parse().map_err(|_| format!("'{s}' is not a brick size"))?;
        vec![n; 3]
    };
    let d = [v[0], v[1], v[2]];
    brickcast_core::BrickShape::new(d).map_err(|e| e.to_string())?;
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn parsers_reject_bad_values() {
        assert!(parse_brick("24").is_err());
        assert_eq!(parse_brick("16x32x8").unwrap(), [16, 32, 8]);
        assert!(parse_size("0x10").is_err());
        assert!(parse_size("512").is_err());
        assert!(parse_dims("1000000,1000000,1000000").is_err());
        assert!(parse_vec3("1,0,1").is_err());
        assert!(parse_color("1,2,0").is_err());
        assert_eq!(parse_background("Transparent"), Ok(BackgroundArg::Transparent));
        assert_eq!(parse_background("0,0.5,1"), Ok(BackgroundArg::Color([0.0, 0.5, 1.0])));
        assert!(parse_background("clear").is_err());
    }
}
