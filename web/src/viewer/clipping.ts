// Crop box (six sliders, as fractions of the volume's world bounds) and one
// clip plane (through the volume's centre plus an offset, normal along a
// chosen viewing direction; the far side is kept), as core's `Clipping`.

import { ClippingJson, Vec3 } from "../api/protocol";
import { button, checkbox, el } from "./dom";

const AXES: { name: string; lo: string; hi: string }[] = [
  { name: "x", lo: "R", hi: "L" },
  { name: "y", lo: "A", hi: "P" },
  { name: "z", lo: "I", hi: "S" },
];
const STEPS = 1000;

export class ClippingControls {
  readonly element: HTMLElement;
  /** Crop fractions: [axis][0 = low, 1 = high]. */
  private crop: [number, number][] = [
    [0, 1],
    [0, 1],
    [0, 1],
  ];
  private sliders: HTMLInputElement[][] = [];
  private planeOn = false;
  private normal: Vec3 = [0, 1, 0];
  private offset = 0;
  private offsetSlider: HTMLInputElement;
  private planeBox: HTMLInputElement;

  constructor(
    private bounds: [Vec3, Vec3],
    /** The current viewing direction, for "align to view". */
    private viewDirection: () => Vec3,
    private onChange: (c: ClippingJson, interactive: boolean) => void,
  ) {
    const rows: HTMLElement[] = [];
    AXES.forEach((a, axis) => {
      const pair = [0, 1].map((side) => {
        const s = el("input", {
          type: "range",
          min: 0,
          max: STEPS,
          value: side * STEPS,
          id: `crop-${a.name}${side ? "1" : "0"}`,
          title: `crop ${a.name} ${side ? "high (" + a.hi + ")" : "low (" + a.lo + ")"}`,
        });
        s.addEventListener("input", () => this.slide(axis, side, true));
        s.addEventListener("change", () => this.slide(axis, side, false));
        return s;
      });
      this.sliders.push(pair);
      rows.push(
        el("div", { class: "crop-row" }, el("span", { class: "row-label", text: `${a.lo}–${a.hi}` }), el("div", { class: "crop-pair" }, ...pair)),
      );
    });
    this.planeBox = checkbox("clip-plane", false, (v) => {
      this.planeOn = v;
      if (v) this.normal = this.viewDirection();
      this.emit(false);
    });
    this.offsetSlider = el("input", { type: "range", min: -STEPS, max: STEPS, value: 0, id: "clip-offset", title: "clip plane offset" });
    this.offsetSlider.addEventListener("input", () => {
      this.offset = Number(this.offsetSlider.value) / STEPS;
      if (this.planeOn) this.emit(true);
    });
    this.offsetSlider.addEventListener("change", () => this.planeOn && this.emit(false));
    this.element = el(
      "div",
      {},
      ...rows,
      el("div", { class: "row" }, el("label", { class: "row-label", for: "clip-plane", text: "Clip plane" }), this.planeBox, this.offsetSlider),
      el(
        "div",
        { class: "buttons" },
        button("Align to view", "clip plane normal along the viewing direction", () => {
          this.normal = this.viewDirection();
          this.setPlane(true);
        }),
        button("Flip", "keep the other side", () => {
          this.normal = [-this.normal[0], -this.normal[1], -this.normal[2]];
          this.offset = -this.offset;
          this.offsetSlider.value = String(Math.round(this.offset * STEPS));
          this.setPlane(true);
        }),
        button("Reset", "no crop, no clip plane", () => this.reset(), { id: "clip-reset" }),
      ),
    );
  }

  private slide(axis: number, side: number, interactive: boolean): void {
    const [lo, hi] = this.sliders[axis];
    let a = Number(lo.value);
    let b = Number(hi.value);
    // Keep at least 1 % of the extent between the two planes.
    if (b - a < STEPS / 100) {
      if (side === 0) a = b - STEPS / 100;
      else b = a + STEPS / 100;
      lo.value = String(a);
      hi.value = String(b);
    }
    this.crop[axis] = [Number(lo.value) / STEPS, Number(hi.value) / STEPS];
    this.emit(interactive);
  }

  private setPlane(on: boolean): void {
    this.planeOn = on;
    this.planeBox.checked = on;
    this.emit(false);
  }

  togglePlane(): void {
    if (!this.planeOn) this.normal = this.viewDirection();
    this.setPlane(!this.planeOn);
  }

  reset(): void {
    this.crop = [
      [0, 1],
      [0, 1],
      [0, 1],
    ];
    this.sliders.forEach(([lo, hi]) => {
      lo.value = "0";
      hi.value = String(STEPS);
    });
    this.offset = 0;
    this.offsetSlider.value = "0";
    this.setPlane(false);
  }

  value(): ClippingJson {
    const [lo, hi] = this.bounds;
    const full = this.crop.every(([a, b]) => a <= 0 && b >= 1);
    const at = (axis: number, f: number) => lo[axis] + f * (hi[axis] - lo[axis]);
    // The box grows by half a millimetre beyond the voxel centres, so that "uncropped" cuts nothing.
    const crop: [Vec3, Vec3] | null = full
      ? null
      : [
          [0, 1, 2].map((a) => at(a, this.crop[a][0]) - (this.crop[a][0] <= 0 ? 0.5 : 0)) as Vec3,
          [0, 1, 2].map((a) => at(a, this.crop[a][1]) + (this.crop[a][1] >= 1 ? 0.5 : 0)) as Vec3,
        ];
    let plane: [Vec3, Vec3] | null = null;
    if (this.planeOn) {
      const radius = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2;
      const d = this.offset * radius;
      const p = [0, 1, 2].map((a) => (lo[a] + hi[a]) / 2 + d * this.normal[a]) as Vec3;
      plane = [p, this.normal];
    }
    return { crop, plane };
  }

  private emit(interactive: boolean): void {
    this.onChange(this.value(), interactive);
  }
}
