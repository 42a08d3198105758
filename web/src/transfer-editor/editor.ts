// Transfer-function editor: opacity control points over the volume's
// histogram (log counts), and colour stops on a bar beneath.
//
//  * opacity: drag a point; click on empty space adds one (and drags it);
//    right-click (or double-click) a point removes it. The vertical axis is
//    √α, so that the small opacities of translucent presets stay editable.
//  * colour: drag a stop along the bar; click a stop to pick its colour;
//    click the bar to add a stop; right-click (or double-click) removes one.
//  * window/level: Alt- or middle-drag anywhere moves every point
//    (horizontal: level) and spreads or narrows them about their centre
//    (vertical: window).
// Values are data values (HU for CT). Changes are reported with
// `interactive: true` while a gesture lasts and `false` when it ends.

import { Histogram, TransferJson } from "../api/protocol";

type Rgb = [number, number, number];
type Hit = { kind: "opacity"; index: number } | { kind: "color"; index: number } | null;

const CURVE_H = 132;
const GAP = 6;
const BAR_H = 18;
const PAD = 6;
const HIT = 8;

export class TransferEditor {
  readonly canvas: HTMLCanvasElement;
  private ctx: CanvasRenderingContext2D;
  private tf: TransferJson;
  private logCounts: number[];
  private drag: { hit: Hit; moved: boolean; x0: number; y0: number; start: TransferJson } | null = null;
  private wl: { x0: number; y0: number; start: TransferJson } | null = null;
  private hover: Hit = null;
  private picker: HTMLInputElement;
  private readout: HTMLElement;

  constructor(
    parent: HTMLElement,
    private hist: Histogram,
    tf: TransferJson,
    private onChange: (tf: TransferJson, interactive: boolean) => void,
  ) {
    this.tf = clone(tf);
    const max = Math.max(1, ...hist.counts);
    this.logCounts = hist.counts.map((c) => Math.log1p(c) / Math.log1p(max));
    this.canvas = document.createElement("canvas");
    this.canvas.className = "tf-canvas";
    this.canvas.setAttribute("aria-label", "transfer function editor");
    this.readout = document.createElement("div");
    this.readout.className = "tf-readout";
    this.picker = document.createElement("input");
    this.picker.type = "color";
    this.picker.className = "tf-picker";
    parent.append(this.canvas, this.readout, this.picker);
    this.ctx = this.canvas.getContext("2d")!;
    this.bind();
    new ResizeObserver(() => this.draw()).observe(this.canvas);
    this.draw();
  }

  get value(): TransferJson {
    return clone(this.tf);
  }

  set value(tf: TransferJson) {
    this.tf = clone(tf);
    this.draw();
  }

  // Geometry: CSS pixels within the canvas.
  private width(): number {
    return this.canvas.clientWidth || 300;
  }
  private x(v: number): number {
    const { lo, hi } = this.hist;
    const t = (Math.min(hi, Math.max(lo, v)) - lo) / (hi - lo || 1);
    return PAD + t * (this.width() - 2 * PAD);
  }
  private valueAt(x: number): number {
    const { lo, hi } = this.hist;
    const t = (x - PAD) / Math.max(1, this.width() - 2 * PAD);
    return lo + Math.min(1, Math.max(0, t)) * (hi - lo);
  }
  private y(alpha: number): number {
    return PAD + (1 - Math.sqrt(Math.min(1, Math.max(0, alpha)))) * (CURVE_H - 2 * PAD);
  }
  private alphaAt(y: number): number {
    const t = 1 - (y - PAD) / (CURVE_H - 2 * PAD);
    const s = Math.min(1, Math.max(0, t));
    return s * s;
  }
  private barTop(): number {
    return CURVE_H + GAP;
  }

  private hit(x: number, y: number): Hit {
    if (y >= this.barTop() - 2) {
      let best = -1;
      let bestD = HIT;
      this.tf.colors.forEach((c, i) => {
        const d = Math.abs(this.x(c[0]) - x);
        if (d <= bestD) [best, bestD] = [i, d];
      });
      return best >= 0 ? { kind: "color", index: best } : null;
    }
    let best = -1;
    let bestD = HIT;
    this.tf.opacities.forEach((o, i) => {
      const d = Math.hypot(this.x(o[0]) - x, this.y(o[1]) - y);
      if (d <= bestD) [best, bestD] = [i, d];
    });
    return best >= 0 ? { kind: "opacity", index: best } : null;
  }

  private bind(): void {
    const c = this.canvas;
    const pos = (e: PointerEvent | MouseEvent) => {
      const r = c.getBoundingClientRect();
      return [e.clientX - r.left, e.clientY - r.top] as const;
    };
    c.addEventListener("contextmenu", (e) => {
      e.preventDefault();
      const [x, y] = pos(e);
      this.remove(this.hit(x, y));
    });
    c.addEventListener("dblclick", (e) => {
      const [x, y] = pos(e);
      const h = this.hit(x, y);
      if (h) this.remove(h);
    });
    c.addEventListener("pointerdown", (e) => {
      if (e.button === 2) return;
      const [x, y] = pos(e);
      c.setPointerCapture(e.pointerId);
      e.preventDefault();
      if (e.altKey || e.button === 1) {
        this.wl = { x0: x, y0: y, start: clone(this.tf) };
        return;
      }
      let hit = this.hit(x, y);
      if (!hit) hit = this.add(x, y);
      this.drag = { hit, moved: false, x0: x, y0: y, start: clone(this.tf) };
    });
    c.addEventListener("pointermove", (e) => {
      const [x, y] = pos(e);
      if (this.wl) {
        this.windowLevel(x - this.wl.x0, y - this.wl.y0);
        return;
      }
      if (!this.drag) {
        const h = this.hit(x, y);
        if (JSON.stringify(h) !== JSON.stringify(this.hover)) {
          this.hover = h;
          this.draw();
        }
        this.showReadout(h, x, y);
        return;
      }
      if (Math.hypot(x - this.drag.x0, y - this.drag.y0) > 2) this.drag.moved = true;
      if (this.drag.moved) this.move(this.drag.hit, x, y);
    });
    const end = (e: PointerEvent) => {
      if (this.wl) {
        this.wl = null;
        this.onChange(this.value, false);
        return;
      }
      const d = this.drag;
      if (!d) return;
      this.drag = null;
      if (!d.moved && d.hit?.kind === "color" && JSON.stringify(d.start) === JSON.stringify(this.tf)) {
        this.pick(d.hit.index);
        return;
      }
      this.onChange(this.value, false);
      const [x, y] = pos(e);
      this.showReadout(this.hit(x, y), x, y);
    };
    c.addEventListener("pointerup", end);
    c.addEventListener("pointercancel", end);
    c.addEventListener("pointerleave", () => {
      if (!this.drag) this.readout.textContent = "";
    });
  }

  /** Adds a point or stop at (x, y); returns it. */
  private add(x: number, y: number): Hit {
    const v = this.valueAt(x);
    if (y >= this.barTop() - 2) {
      const rgb = colorAt(this.tf, v);
      const i = insertionIndex(this.tf.colors, v);
      this.tf.colors.splice(i, 0, [v, ...rgb]);
      this.changed(true);
      return { kind: "color", index: i };
    }
    const i = insertionIndex(this.tf.opacities, v);
    this.tf.opacities.splice(i, 0, [v, this.alphaAt(y)]);
    this.changed(true);
    return { kind: "opacity", index: i };
  }

  private remove(h: Hit): void {
    if (!h) return;
    const list = h.kind === "opacity" ? this.tf.opacities : this.tf.colors;
    if (list.length <= 1) return;
    list.splice(h.index, 1);
    this.hover = null;
    this.changed(false);
  }

  private move(h: Hit, x: number, y: number): void {
    if (!h) return;
    const list: number[][] = h.kind === "opacity" ? this.tf.opacities : this.tf.colors;
    // Keep the points sorted: a point moves between its neighbours.
    const lo = h.index > 0 ? list[h.index - 1][0] : -Infinity;
    const hi = h.index < list.length - 1 ? list[h.index + 1][0] : Infinity;
    list[h.index][0] = Math.min(hi, Math.max(lo, this.valueAt(x)));
    if (h.kind === "opacity") list[h.index][1] = this.alphaAt(y);
    this.changed(true);
    this.showReadout(h, x, y);
  }

  private windowLevel(dx: number, dy: number): void {
    const start = this.wl!.start;
    const { lo, hi } = this.hist;
    const shift = (dx / Math.max(1, this.width() - 2 * PAD)) * (hi - lo);
    const spread = Math.exp(dy / 100);
    // The centre: middle of the points with any opacity.
    const visible = start.opacities.filter((o) => o[1] > 0);
    const pts = visible.length ? visible : start.opacities;
    const centre = (pts[0][0] + pts[pts.length - 1][0]) / 2;
    const map = (v: number) => centre + shift + (v - centre) * spread;
    this.tf = {
      ...clone(start),
      colors: start.colors.map((c) => [map(c[0]), c[1], c[2], c[3]]),
      opacities: start.opacities.map((o) => [map(o[0]), o[1]]),
    };
    this.readout.textContent = `level ${fmt(centre + shift)} · window ×${spread.toFixed(2)}`;
    this.changed(true);
  }

  private pick(index: number): void {
    const c = this.tf.colors[index];
    this.picker.value = toHex([c[1], c[2], c[3]]);
    this.picker.oninput = () => {
      const rgb = fromHex(this.picker.value);
      this.tf.colors[index] = [this.tf.colors[index][0], ...rgb];
      this.changed(true);
    };
    this.picker.onchange = () => this.onChange(this.value, false);
    this.picker.click();
  }

  private changed(interactive: boolean): void {
    this.draw();
    this.onChange(this.value, interactive);
  }

  private showReadout(h: Hit, x: number, y: number): void {
    if (h?.kind === "opacity") {
      const o = this.tf.opacities[h.index];
      this.readout.textContent = `${fmt(o[0])} · α ${o[1].toFixed(3)}`;
    } else if (h?.kind === "color") {
      this.readout.textContent = `${fmt(this.tf.colors[h.index][0])} · click for colour`;
    } else if (y < CURVE_H) {
      const bin = Math.floor(((this.valueAt(x) - this.hist.lo) / (this.hist.hi - this.hist.lo || 1)) * this.hist.counts.length);
      const n = this.hist.counts[Math.min(this.hist.counts.length - 1, Math.max(0, bin))];
      this.readout.textContent = `${fmt(this.valueAt(x))} · ${n.toLocaleString()} voxels`;
    } else {
      this.readout.textContent = `${fmt(this.valueAt(x))}`;
    }
  }

  draw(): void {
    const c = this.canvas;
    const dpr = window.devicePixelRatio || 1;
    const w = this.width();
    const h = this.barTop() + BAR_H + PAD;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr);
      c.height = Math.round(h * dpr);
      c.style.height = `${h}px`;
    }
    const g = this.ctx;
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    // Histogram, log counts.
    g.fillStyle = "#1b1e24";
    g.fillRect(0, 0, w, CURVE_H);
    g.fillStyle = "#3a4150";
    const n = this.logCounts.length;
    const bw = (w - 2 * PAD) / n;
    this.logCounts.forEach((t, i) => {
      const bh = t * (CURVE_H - 2 * PAD);
      g.fillRect(PAD + i * bw, CURVE_H - PAD - bh, Math.max(1, bw - 0.5), bh);
    });
    // Opacity curve, filled with the colours.
    const grad = g.createLinearGradient(PAD, 0, w - PAD, 0);
    const { lo, hi } = this.hist;
    for (let i = 0; i <= 32; i++) {
      const v = lo + ((hi - lo) * i) / 32;
      const rgb = colorAt(this.tf, v);
      grad.addColorStop(i / 32, `rgba(${rgb.map((x) => Math.round(x * 255)).join(",")},0.55)`);
    }
    const pts = this.tf.opacities;
    g.beginPath();
    g.moveTo(PAD, CURVE_H - PAD);
    g.lineTo(PAD, this.y(pts[0][1]));
    for (const [v, a] of pts) g.lineTo(this.x(v), this.y(a));
    g.lineTo(w - PAD, this.y(pts[pts.length - 1][1]));
    g.lineTo(w - PAD, CURVE_H - PAD);
    g.closePath();
    g.fillStyle = grad;
    g.fill();
    g.beginPath();
    g.moveTo(PAD, this.y(pts[0][1]));
    for (const [v, a] of pts) g.lineTo(this.x(v), this.y(a));
    g.lineTo(w - PAD, this.y(pts[pts.length - 1][1]));
    g.strokeStyle = "#e8e8e8";
    g.lineWidth = 1.5;
    g.stroke();
    pts.forEach(([v, a], i) => {
      const hov = this.hover?.kind === "opacity" && this.hover.index === i;
      g.beginPath();
      g.arc(this.x(v), this.y(a), hov ? 6 : 4.5, 0, 2 * Math.PI);
      g.fillStyle = hov ? "#ffd166" : "#f4f4f4";
      g.fill();
      g.strokeStyle = "#111";
      g.lineWidth = 1;
      g.stroke();
    });
    // Colour bar and stops.
    const top = this.barTop();
    const bar = g.createLinearGradient(PAD, 0, w - PAD, 0);
    for (let i = 0; i <= 64; i++) {
      const rgb = colorAt(this.tf, lo + ((hi - lo) * i) / 64);
      bar.addColorStop(i / 64, `rgb(${rgb.map((x) => Math.round(x * 255)).join(",")})`);
    }
    g.fillStyle = bar;
    g.fillRect(PAD, top, w - 2 * PAD, BAR_H);
    this.tf.colors.forEach(([v, r, gg, b], i) => {
      const x = this.x(v);
      const hov = this.hover?.kind === "color" && this.hover.index === i;
      g.beginPath();
      g.moveTo(x, top + BAR_H - 7);
      g.lineTo(x - 5, top + BAR_H + 3);
      g.lineTo(x + 5, top + BAR_H + 3);
      g.closePath();
      g.fillStyle = toHex([r, gg, b]);
      g.fill();
      g.strokeStyle = hov ? "#ffd166" : "#f4f4f4";
      g.lineWidth = hov ? 2 : 1;
      g.stroke();
    });
  }
}

/** A deep copy; the gradient opacity, shading and lighting (not edited here) are kept. */
function clone(tf: TransferJson): TransferJson {
  return {
    ...tf,
    colors: tf.colors.map((c) => [c[0], c[1], c[2], c[3]]),
    opacities: tf.opacities.map((o) => [o[0], o[1]]),
    ...(tf.gradient_opacities && { gradient_opacities: tf.gradient_opacities.map((g) => [g[0], g[1]] as [number, number]) }),
    ...(tf.lighting && { lighting: { ...tf.lighting } }),
  };
}

function insertionIndex(list: number[][], v: number): number {
  const i = list.findIndex((p) => p[0] > v);
  return i < 0 ? list.length : i;
}

/** Piecewise-linear colour at `v`, clamped (core's `TransferFunction::color`). */
export function colorAt(tf: TransferJson, v: number): Rgb {
  const c = tf.colors;
  if (v <= c[0][0]) return [c[0][1], c[0][2], c[0][3]];
  const last = c[c.length - 1];
  if (v >= last[0]) return [last[1], last[2], last[3]];
  const i = c.findIndex((p) => p[0] > v);
  const [v0, r0, g0, b0] = c[i - 1];
  const [v1, r1, g1, b1] = c[i];
  const t = v1 > v0 ? (v - v0) / (v1 - v0) : 1;
  return [r0 + (r1 - r0) * t, g0 + (g1 - g0) * t, b0 + (b1 - b0) * t];
}

function toHex(rgb: Rgb): string {
  return "#" + rgb.map((x) => Math.round(Math.min(1, Math.max(0, x)) * 255).toString(16).padStart(2, "0")).join("");
}

function fromHex(s: string): Rgb {
  const n = parseInt(s.slice(1), 16);
  return [((n >> 16) & 255) / 255, ((n >> 8) & 255) / 255, (n & 255) / 255];
}

function fmt(v: number): string {
  return Math.abs(v) >= 100 ? v.toFixed(0) : v.toFixed(1);
}

/** A grey ramp over [level − window/2, level + window/2]: the window/level of a projection. */
export function windowRamp(window: number, level: number): TransferJson {
  const a = level - Math.max(1e-6, window) / 2;
  const b = level + Math.max(1e-6, window) / 2;
  return {
    colors: [
      [a, 0, 0, 0],
      [b, 1, 1, 1],
    ],
    opacities: [
      [a, 0],
      [b, 1],
    ],
    unit_distance: 1,
  };
}
