// The camera as the user moves it: orientation (a rotation from the anterior
// view, core's `ViewSettings::orientation`), pan and zoom.
//
// Orientation columns are the camera's right, direction of projection (dop)
// and up in world (patient LPS) space; (right, up, −dop) is right-handed.
// Dragging by (dx, dy) pixels turns the volume about the screen axis
// dx·up + dy·right, so the point under the cursor follows it; the camera turns
// the other way: R ← rot(axis, −θ)·R.

import { Mat3, Projection, Vec3, ViewJson } from "../api/protocol";

export type StandardView = "A" | "P" | "L" | "R" | "S" | "I";

/** Orientation from direction of projection and view-up. */
function fromDopUp(dop: Vec3, up: Vec3): Mat3 {
  const right = cross(dop, up);
  return [
    [right[0], dop[0], up[0]],
    [right[1], dop[1], up[1]],
    [right[2], dop[2], up[2]],
  ];
}

/** The six standard views (LPS: +x left, +y posterior, +z superior). */
export const STANDARD_VIEWS: Record<StandardView, { label: string; orientation: Mat3 }> = {
  A: { label: "anterior", orientation: fromDopUp([0, 1, 0], [0, 0, 1]) },
  P: { label: "posterior", orientation: fromDopUp([0, -1, 0], [0, 0, 1]) },
  L: { label: "left", orientation: fromDopUp([-1, 0, 0], [0, 0, 1]) },
  R: { label: "right", orientation: fromDopUp([1, 0, 0], [0, 0, 1]) },
  // From above and below: anterior at the top of the image.
  S: { label: "superior", orientation: fromDopUp([0, 0, -1], [0, -1, 0]) },
  I: { label: "inferior", orientation: fromDopUp([0, 0, 1], [0, -1, 0]) },
};

export function cross(a: Vec3, b: Vec3): Vec3 {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}

export function column(m: Mat3, c: number): Vec3 {
  return [m[0][c], m[1][c], m[2][c]];
}

function normalize(v: Vec3): Vec3 {
  const l = Math.hypot(v[0], v[1], v[2]);
  return l > 0 ? [v[0] / l, v[1] / l, v[2] / l] : v;
}

/** Rotation by `angle` radians about the unit `axis` (right-handed). */
export function rotation(axis: Vec3, angle: number): Mat3 {
  const [x, y, z] = normalize(axis);
  const c = Math.cos(angle);
  const s = Math.sin(angle);
  const t = 1 - c;
  return [
    [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
    [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
    [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
  ];
}

export function multiply(a: Mat3, b: Mat3): Mat3 {
  const m = (r: number, c: number) => a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
  return [
    [m(0, 0), m(0, 1), m(0, 2)],
    [m(1, 0), m(1, 1), m(1, 2)],
    [m(2, 0), m(2, 1), m(2, 2)],
  ];
}

/** Re-orthonormalizes (Gram–Schmidt on dop, then up), against drift over many drags. */
function orthonormalize(m: Mat3): Mat3 {
  const dop = normalize(column(m, 1));
  const u = column(m, 2);
  const d = u[0] * dop[0] + u[1] * dop[1] + u[2] * dop[2];
  const up = normalize([u[0] - d * dop[0], u[1] - d * dop[1], u[2] - d * dop[2]]);
  return fromDopUp(dop, up);
}

export class Trackball {
  orientation: Mat3 = STANDARD_VIEWS.A.orientation;
  pan: [number, number] = [0, 0];
  zoom = 1;
  projection: Projection = "orthographic";

  reset(): void {
    this.orientation = STANDARD_VIEWS.A.orientation;
    this.pan = [0, 0];
    this.zoom = 1;
  }

  standard(v: StandardView): void {
    this.orientation = STANDARD_VIEWS[v].orientation;
    this.pan = [0, 0];
  }

  /** Turns by a drag of (dx, dy) pixels on a canvas `height` pixels tall (half a turn per height). */
  rotate(dx: number, dy: number, height: number): void {
    const angle = (Math.PI * Math.hypot(dx, dy)) / Math.max(height, 1);
    if (angle === 0) return;
    const up = column(this.orientation, 2);
    const right = column(this.orientation, 0);
    const axis: Vec3 = [dx * up[0] + dy * right[0], dx * up[1] + dy * right[1], dx * up[2] + dy * right[2]];
    this.orientation = orthonormalize(multiply(rotation(axis, -angle), this.orientation));
  }

  /** Turns the camera about the viewing direction (positive: the image turns counter-clockwise). */
  roll(angle: number): void {
    this.orientation = orthonormalize(multiply(rotation(column(this.orientation, 1), angle), this.orientation));
  }

  /** Moves the image with the cursor by (dx, dy) pixels. */
  panBy(dx: number, dy: number, height: number): void {
    const k = 2 / Math.max(height, 1) / this.zoom;
    this.pan = [this.pan[0] - dx * k, this.pan[1] + dy * k];
  }

  /** Zooms by `factor`, keeping the point under (cx, cy) (canvas pixels) in place. */
  zoomAt(factor: number, cx: number, cy: number, width: number, height: number): void {
    const z0 = this.zoom;
    const z1 = Math.min(100, Math.max(0.05, z0 * factor));
    const h2 = Math.max(height, 1) / 2;
    const c = [(cx - width / 2) / h2, -(cy - height / 2) / h2];
    this.pan = [this.pan[0] + c[0] * (1 / z0 - 1 / z1), this.pan[1] + c[1] * (1 / z0 - 1 / z1)];
    this.zoom = z1;
  }

  /** Direction of projection (world). */
  direction(): Vec3 {
    return column(this.orientation, 1);
  }

  json(): ViewJson {
    return { projection: this.projection, zoom: this.zoom, orientation: this.orientation, pan: this.pan, view_angle: 30 };
  }
}
