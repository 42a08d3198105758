// The image: frames from the server painted on a canvas, and the mouse,
// wheel and touch gestures that move the camera.
//
//  drag: rotate (trackball) · shift-, ctrl- or right-drag: pan ·
//  wheel or pinch: zoom about the cursor · two-finger drag: pan.
// Cut (interactive) frames are smaller than the canvas: they are stretched
// to fill it, and replaced by the full-quality frame when input stops.

import { FrameHeader } from "../api/protocol";
import { Trackball } from "../camera/trackball";

/** Quiet time after the last wheel event before the gesture counts as ended. */
const WHEEL_END_MS = 160;

export class ImageCanvas {
  readonly canvas: HTMLCanvasElement;
  private ctx: CanvasRenderingContext2D;
  private lastFrame = 0;
  private bitmap: ImageBitmap | null = null;
  private pointers = new Map<number, { x: number; y: number }>();
  private mode: "rotate" | "pan" | null = null;
  private wheelTimer = 0;

  constructor(
    parent: HTMLElement,
    private camera: Trackball,
    /** The camera changed; `interactive` while the gesture lasts. */
    private onCamera: (interactive: boolean) => void,
    /** The canvas got a new size (CSS pixels). */
    private onResize: (w: number, h: number) => void,
  ) {
    this.canvas = document.createElement("canvas");
    this.canvas.className = "view-canvas";
    this.canvas.tabIndex = 0;
    this.canvas.setAttribute("aria-label", "volume rendering: drag to rotate, shift-drag to pan, wheel to zoom");
    parent.append(this.canvas);
    this.ctx = this.canvas.getContext("2d")!;
    this.bind();
    new ResizeObserver(() => this.resize()).observe(parent);
  }

  size(): [number, number] {
    return [this.canvas.width, this.canvas.height];
  }

  private resize(): void {
    const p = this.canvas.parentElement!;
    const w = Math.max(16, Math.min(4096, Math.floor(p.clientWidth)));
    const h = Math.max(16, Math.min(4096, Math.floor(p.clientHeight)));
    if (w === this.canvas.width && h === this.canvas.height) return;
    this.canvas.width = w;
    this.canvas.height = h;
    this.paint();
    this.onResize(w, h);
  }

  /** Paints a frame unless a newer one was painted already (decoding is asynchronous). */
  async show(header: FrameHeader, image: Blob): Promise<boolean> {
    const bitmap = await createImageBitmap(image);
    if (header.frame < this.lastFrame) {
      bitmap.close();
      return false;
    }
    this.lastFrame = header.frame;
    this.bitmap?.close();
    this.bitmap = bitmap;
    this.paint();
    return true;
  }

  private paint(): void {
    const g = this.ctx;
    g.fillStyle = "#000";
    g.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.bitmap) return;
    g.imageSmoothingEnabled = true;
    g.imageSmoothingQuality = "high";
    g.drawImage(this.bitmap, 0, 0, this.canvas.width, this.canvas.height);
  }

  private bind(): void {
    const c = this.canvas;
    c.addEventListener("contextmenu", (e) => e.preventDefault());
    c.addEventListener("pointerdown", (e) => {
      c.setPointerCapture(e.pointerId);
      c.focus();
      this.pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
      this.mode = e.button === 2 || e.shiftKey || e.ctrlKey || this.pointers.size > 1 ? "pan" : "rotate";
      e.preventDefault();
    });
    c.addEventListener("pointermove", (e) => {
      const p = this.pointers.get(e.pointerId);
      if (!p || !this.mode) return;
      const [w, h] = this.size();
      if (this.pointers.size === 2) {
        // Pinch: the distance between the fingers zooms, their midpoint pans.
        const [a, b] = [...this.pointers.values()];
        const before = Math.hypot(a.x - b.x, a.y - b.y);
        const mid0 = [(a.x + b.x) / 2, (a.y + b.y) / 2];
        p.x = e.clientX;
        p.y = e.clientY;
        const after = Math.hypot(a.x - b.x, a.y - b.y);
        const mid1 = [(a.x + b.x) / 2, (a.y + b.y) / 2];
        if (before > 0) {
          const r = c.getBoundingClientRect();
          this.camera.zoomAt(after / before, mid1[0] - r.left, mid1[1] - r.top, w, h);
        }
        this.camera.panBy(mid1[0] - mid0[0], mid1[1] - mid0[1], h);
        this.onCamera(true);
        return;
      }
      const dx = e.clientX - p.x;
      const dy = e.clientY - p.y;
      p.x = e.clientX;
      p.y = e.clientY;
      if (dx === 0 && dy === 0) return;
      if (this.mode === "pan") this.camera.panBy(dx, dy, h);
      else this.camera.rotate(dx, dy, h);
      this.onCamera(true);
    });
    const end = (e: PointerEvent) => {
      if (!this.pointers.delete(e.pointerId)) return;
      if (this.pointers.size === 0) {
        this.mode = null;
        this.onCamera(false);
      }
    };
    c.addEventListener("pointerup", end);
    c.addEventListener("pointercancel", end);
    c.addEventListener(
      "wheel",
      (e) => {
        e.preventDefault();
        const r = c.getBoundingClientRect();
        const [w, h] = this.size();
        // Pixels, lines or pages: about 10 % per notch either way.
        const unit = e.deltaMode === 1 ? 33 : e.deltaMode === 2 ? 400 : 1;
        this.camera.zoomAt(Math.exp((-e.deltaY * unit) / 1000), e.clientX - r.left, e.clientY - r.top, w, h);
        this.onCamera(true);
        clearTimeout(this.wheelTimer);
        this.wheelTimer = window.setTimeout(() => this.onCamera(false), WHEEL_END_MS);
      },
      { passive: false },
    );
  }
}
