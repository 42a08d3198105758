// The viewer's wire format: the types of /api/info, /api/presets and the
// WebSocket messages (crates/server/src/protocol.rs is the reference).

export type Vec3 = [number, number, number];
/** Row-major 3×3 rotation; columns are the camera's right, direction of projection and up (world LPS). */
export type Mat3 = [Vec3, Vec3, Vec3];

export interface Histogram {
  lo: number;
  hi: number;
  counts: number[];
}

export interface Info {
  name: string;
  modality: string | null;
  description: string | null;
  /** Warnings of the load (e.g. DICOM files skipped): shown in a banner above the image. */
  warnings: string[];
  dims: Vec3;
  spacing: Vec3;
  origin: Vec3;
  world_bounds: [Vec3, Vec3];
  value_range: [number, number];
  default_sample_distance: number;
  sample_distance_range: [number, number];
  /** The preset of the first frame: `default_presets.composite`. */
  default_preset: string;
  /** core's default preset per blend mode (`presets::default_for`). */
  default_presets: Record<Blend, string>;
  histogram: Histogram;
  /** core's lighting when neither the user nor the transfer function sets it. */
  default_lighting: Lighting;
  /** Largest ambient / diffuse / specular, and specular power, a tab may set. */
  max_lighting: [number, number];
  /** Largest file `POST /api/tf/import` takes, bytes. */
  max_tf_file_bytes: number;
  max_edge: number;
  max_message_bytes: number;
  jpeg_quality: number;
  target_fps: number;
  threads: number;
  version: string;
  /** The label map, when `brickcast view --labels` gave one. */
  labels: LabelsInfo | null;
}

/** How labels meet the CT (core's `LabelMode`). */
export type LabelMode = "alone" | "fused" | "colorize";

/** One label as /api/info lists it (core's `LabelRow`). */
export interface LabelRow {
  value: number;
  name: string;
  /** Linear RGB in [0, 1]. */
  color: Vec3;
  opacity: number;
  visible: boolean;
  voxels: number;
  ml: number;
}

export interface LabelsInfo {
  name: string;
  format: string;
  dims: Vec3;
  layers: number;
  /** The mode the tab starts in. */
  mode: LabelMode;
  labels: LabelRow[];
}

/** One label's edit (server's `LabelEdit`). */
export interface LabelEdit {
  value: number;
  visible: boolean;
  opacity: number;
  color: Vec3;
}

/** The `labels` section of an update: the mode, the solo label (0: none) and edited labels. */
export interface LabelsJson {
  mode: LabelMode;
  solo: number;
  edits: LabelEdit[];
}

/** The answer to a pick: the label under the pixel, or null. */
export interface PickReply {
  type: "pick";
  seq: number;
  x: number;
  y: number;
  label: { value: number; name: string; layer: number; world: Vec3; depth: number } | null;
}

/** Lighting coefficients (core's `Lighting`, VTK's `vtkVolumeProperty` names). */
export interface Lighting {
  ambient: number;
  diffuse: number;
  specular: number;
  specular_power: number;
}

/**
 * A transfer function in data values (HU for CT): `[value, r, g, b]`,
 * `[value, alpha]`, optional `[gradient magnitude, factor]`, and the
 * shading and lighting it asks for (core's `TransferJson`).
 */
export interface TransferJson {
  colors: [number, number, number, number][];
  opacities: [number, number][];
  unit_distance: number;
  gradient_opacities?: [number, number][];
  shading?: boolean;
  lighting?: Lighting;
}

export interface Preset {
  name: string;
  description: string;
  /** brickcast's own, or one of 3D Slicer's. */
  origin: "brickcast" | "slicer";
  tf: TransferJson;
}

export type Blend = "composite" | "mip" | "minip" | "average";
export type Projection = "orthographic" | "perspective";

/** core's ViewSettings (the fields the viewer sets). */
export interface ViewJson {
  projection: Projection;
  zoom: number;
  orientation: Mat3;
  pan: [number, number];
  view_angle: number;
}

/** core's `Interpolation`: trilinear, or the nearest voxel (true voxels). */
export type Interpolation = "linear" | "nearest";

export interface RenderJson {
  blend: Blend;
  shading: boolean;
  interpolation: Interpolation;
  sample_distance: number | null;
  background: Vec3;
  /** Overrides the transfer function's lighting. */
  lighting: Lighting;
}

/** core's Clipping: crop box `[lo, hi]` and plane `[point, normal]`, world mm. */
export interface ClippingJson {
  crop: [Vec3, Vec3] | null;
  plane: [Vec3, Vec3] | null;
}

/** The sections of an update; each replaces the server's copy whole. */
export interface Sections {
  size: [number, number];
  view: ViewJson;
  tf: TransferJson;
  render: RenderJson;
  clipping: ClippingJson;
  jpeg_quality: number;
  /** Only with a label map. */
  labels?: LabelsJson;
}

export interface FrameHeader {
  type: "frame" | "still";
  seq: number;
  frame: number;
  width: number;
  height: number;
  full_width: number;
  full_height: number;
  interactive: boolean;
  scale: number;
  step: number;
  sample_distance: number;
  render_ms: number;
  encode_ms: number;
  fps: number;
  mime: string;
}

/** Splits a binary message `[u32 LE n][n bytes JSON header][image]`. */
export function unpack(buf: ArrayBuffer): { header: FrameHeader; image: Blob } {
  const n = new DataView(buf).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n))) as FrameHeader;
  const image = new Blob([new Uint8Array(buf, 4 + n)], { type: header.mime });
  return { header, image };
}

export async function fetchJson<T>(path: string): Promise<T> {
  const r = await fetch(path);
  if (!r.ok) throw new Error(`${path}: HTTP ${r.status}`);
  return (await r.json()) as T;
}

/** POSTs `body` as text; the answer's text, or an Error with the server's reason. */
export async function postText(path: string, body: string): Promise<string> {
  const r = await fetch(path, { method: "POST", body, headers: { "content-type": "text/plain; charset=utf-8" } });
  const text = await r.text();
  if (!r.ok) throw new Error(text.trim() || `${path}: HTTP ${r.status}`);
  return text;
}
