// What the page reports: the connection dot, error toasts, the volume's and
// the last frame's numbers in the "Info" section, and `window.brickcast`,
// which the end-to-end test (and a curious user, in the console) reads.

import { Status } from "../api/connection";
import { FrameHeader, Info, Sections } from "../api/protocol";
import { el } from "./dom";

/** What `window.brickcast` holds. */
export interface Debug {
  /** Recent frame headers, with the page time (ms) they arrived. */
  frames: (FrameHeader & { t: number })[];
  drawn: number;
  firstFrameMs: number | null;
  errors: string[];
  status: Status;
  /** The tab's whole state, as the next reconnect would send it. */
  state?: () => Sections;
}

declare global {
  interface Window {
    brickcast: Debug;
  }
}

/** Frame headers kept in `Debug.frames`. */
const KEEP_FRAMES = 1000;
const TOAST_MS = 5000;

export class StatusView {
  readonly debug: Debug = { frames: [], drawn: 0, firstFrameMs: null, errors: [], status: "connecting" };
  readonly toast = el("div", { class: "toast", role: "status" });
  readonly dot = el("span", { class: "status connecting", title: "connection" });
  readonly frameInfo = el("dl", { class: "frame-info" });
  private toastTimer = 0;

  constructor() {
    window.brickcast = this.debug;
  }

  error(m: string): void {
    this.debug.errors.push(m);
    this.toast.textContent = m;
    this.toast.classList.add("visible");
    clearTimeout(this.toastTimer);
    this.toastTimer = window.setTimeout(() => this.toast.classList.remove("visible"), TOAST_MS);
  }

  status(s: Status): void {
    this.debug.status = s;
    this.dot.className = `status ${s}`;
    this.dot.title = `connection: ${s}`;
  }

  /** A frame arrived (it may be dropped as stale before it is drawn). */
  received(h: FrameHeader): void {
    this.debug.frames.push({ ...h, t: performance.now() });
    if (this.debug.frames.length > KEEP_FRAMES) this.debug.frames.shift();
  }

  /** A frame is on the canvas. */
  drawn(h: FrameHeader): void {
    this.debug.drawn++;
    if (this.debug.firstFrameMs === null) this.debug.firstFrameMs = performance.now();
    const cut = h.interactive ? ` · cut ×${h.scale.toFixed(2)}${h.step > 1 ? `, step ×${h.step.toFixed(1)}` : ""}` : "";
    this.frameInfo.replaceChildren(
      el("dt", { text: "frame" }),
      el("dd", { id: "info-frame", text: `${h.width} × ${h.height}${cut}` }),
      el("dt", { text: "ms/frame" }),
      el("dd", { id: "info-ms", text: `${h.render_ms.toFixed(1)} render + ${h.encode_ms.toFixed(1)} encode` }),
      el("dt", { text: "fps" }),
      el("dd", { id: "info-fps", text: h.fps > 0 ? h.fps.toFixed(1) : "–" }),
      el("dt", { text: "sampling" }),
      el("dd", { text: `${h.sample_distance.toFixed(3)} mm` }),
    );
  }
}

/** The volume's source, dims, spacing and value range. */
export function volumeInfo(info: Info): HTMLElement {
  const fmt = (v: number[], d = 2) => v.map((x) => +x.toFixed(d)).join(" × ");
  const [vlo, vhi] = info.value_range;
  return el(
    "dl",
    { class: "volume-info" },
    el("dt", { text: "source" }),
    el("dd", { text: `${info.name}${info.modality ? " · " + info.modality : ""}` }),
    el("dt", { text: "dims" }),
    el("dd", { id: "info-dims", text: info.dims.join(" × ") }),
    el("dt", { text: "spacing" }),
    el("dd", { text: `${fmt(info.spacing, 3)} mm` }),
    el("dt", { text: "values" }),
    el("dd", { text: `${vlo.toFixed(0)} … ${vhi.toFixed(0)}${info.modality === "CT" ? " HU" : ""}` }),
  );
}
