// The "Labels" section, shown only when the volume has a label map
// (`brickcast view --labels`): the label mode, a search box filtering the
// list by name, and one row per label (colour swatch, which is also its
// colour picker, name, value, voxels and mL, a visibility box, an opacity
// slider and a solo button: show only this one). Edits are the tab's own.
// And the hover readout: the label under the cursor, asked of the server
// (`pick`, on the frame's own rays) once the pointer rests for a moment.

import { Info, LabelEdit, LabelMode, LabelRow, LabelsInfo, LabelsJson, PickReply, Vec3 } from "../api/protocol";
import { el, row, select } from "./dom";

export interface LabelEvents {
  /** The labels changed; `interactive` while the opacity slider is dragged. */
  change(labels: LabelsJson, interactive: boolean): void;
  /** Which label is under pixel (x, y) of the frame. */
  pick(x: number, y: number): void;
}

/** Quiet time of the pointer over the image before a pick is asked. */
const PICK_AFTER_MS = 60;

const MODES: [LabelMode, string][] = [
  ["fused", "inside the volume"],
  ["alone", "labels alone"],
  ["colorize", "colorize the volume"],
];

/** Linear RGB in [0, 1] as `#rrggbb`, and back. */
function hex(c: Vec3): string {
  return "#" + c.map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255).toString(16).padStart(2, "0")).join("");
}
function rgb(h: string): Vec3 {
  return [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16) / 255) as Vec3;
}

export class LabelPanel {
  /** The section's contents, in order. */
  readonly elements: HTMLElement[];
  /** The hover readout, laid over the image. */
  readonly readout: HTMLElement;
  private mode: LabelMode;
  private solo = 0;
  /** Every label's current state, by value. */
  private state = new Map<number, LabelEdit>();
  /** Labels the user changed: sent in full with every update (so a merge or a reconnect loses none). */
  private touched = new Set<number>();
  private rows = new Map<number, { item: HTMLElement; name: string; soloButton: HTMLButtonElement }>();
  private pickTimer = 0;
  /** Where the readout is (CSS pixels in the image) and the frame pixel it names. */
  private pickedAt: [number, number] | null = null;
  private pickedPixel: [number, number] | null = null;

  constructor(
    labels: LabelsInfo,
    private on: LabelEvents,
  ) {
    this.mode = labels.mode;
    for (const l of labels.labels) this.state.set(l.value, { value: l.value, visible: l.visible, opacity: l.opacity, color: l.color });
    const modeSelect = select("label-mode", MODES, this.mode, (m) => {
      this.mode = m;
      this.send(false);
    });
    modeSelect.title = "how labels meet the volume";
    const search = el("input", { type: "search", id: "label-search", placeholder: "search by name", "aria-label": "search labels by name" });
    search.addEventListener("input", () => this.filter(search.value));
    const list = el("div", { class: "label-list", id: "label-list" }, ...labels.labels.map((l) => this.item(l)));
    this.readout = el("div", { class: "label-readout hidden", id: "label-readout", role: "status" });
    this.elements = [
      row("Mode", modeSelect),
      search,
      list,
      el("p", {
        class: "hint",
        text: `${labels.labels.length} labels in ${labels.name} · drawn in the composite mode · hover the image to name one`,
      }),
    ];
  }

  /** The `labels` section of an update: mode, solo and the labels changed so far. */
  json(): LabelsJson {
    const edits = [...this.touched].map((v) => ({ ...this.state.get(v)! }));
    return { mode: this.mode, solo: this.solo, edits };
  }

  /** Hovering `canvas` asks, after a pause, which label is under the pointer. */
  watch(canvas: HTMLCanvasElement): void {
    canvas.addEventListener("pointermove", (e) => {
      clearTimeout(this.pickTimer);
      // Not while dragging: the view is moving.
      if (e.buttons !== 0) return;
      const r = canvas.getBoundingClientRect();
      const x = Math.floor(((e.clientX - r.left) * canvas.width) / r.width);
      const y = Math.floor(((e.clientY - r.top) * canvas.height) / r.height);
      if (x < 0 || y < 0 || x >= canvas.width || y >= canvas.height) return;
      this.pickTimer = window.setTimeout(() => {
        this.pickedAt = [e.clientX - r.left, e.clientY - r.top];
        this.pickedPixel = [x, y];
        this.on.pick(x, y);
      }, PICK_AFTER_MS);
    });
    // The view moves (or the pointer left): the readout would name the wrong label.
    const hide = () => {
      clearTimeout(this.pickTimer);
      this.pickedAt = this.pickedPixel = null;
      this.readout.classList.add("hidden");
    };
    canvas.addEventListener("pointerleave", hide);
    canvas.addEventListener("pointerdown", hide);
    canvas.addEventListener("wheel", hide, { passive: true });
  }

  /** Shows the server's answer to the latest pick. */
  picked(reply: PickReply): void {
    if (!this.pickedAt) return;
    const l = reply.label;
    this.readout.textContent = l ? `${l.name} (${l.value})` : "no label";
    this.readout.dataset.value = l ? String(l.value) : "";
    this.readout.title = l ? `world LPS ${l.world.map((v) => v.toFixed(1)).join(", ")} mm` : "";
    this.readout.style.left = `${this.pickedAt[0] + 14}px`;
    this.readout.style.top = `${this.pickedAt[1] + 14}px`;
    this.readout.classList.remove("hidden");
  }

  /** One label's row. */
  private item(l: LabelRow): HTMLElement {
    const s = this.state.get(l.value)!;
    const v = l.value;
    const swatch = el("input", { type: "color", id: `label-color-${v}`, class: "label-swatch", value: hex(s.color), title: "colour" });
    swatch.addEventListener("input", () => this.edit(v, { color: rgb(swatch.value) }, true));
    swatch.addEventListener("change", () => this.edit(v, { color: rgb(swatch.value) }, false));
    const visible = el("input", { type: "checkbox", id: `label-visible-${v}`, title: "visible" });
    visible.checked = s.visible;
    visible.addEventListener("change", () => this.edit(v, { visible: visible.checked }, false));
    const opacity = el("input", { type: "range", id: `label-opacity-${v}`, min: 0, max: 1, step: 0.05, value: s.opacity, title: "opacity" });
    opacity.addEventListener("input", () => this.edit(v, { opacity: Number(opacity.value) }, true));
    opacity.addEventListener("change", () => this.edit(v, { opacity: Number(opacity.value) }, false));
    const soloButton = el("button", { type: "button", id: `label-solo-${v}`, class: "label-solo", text: "S", title: "solo: show only this label" });
    soloButton.addEventListener("click", () => this.toggleSolo(v));
    const size = `${l.voxels.toLocaleString("en-US")} vx · ${l.ml < 10 ? l.ml.toFixed(2) : l.ml.toFixed(1)} mL`;
    const item = el(
      "div",
      { class: "label-item", "data-value": v },
      visible,
      swatch,
      el("span", { class: "label-name", text: l.name, title: `${l.name} (value ${v})` }),
      el("span", { class: "label-value", text: String(v) }),
      soloButton,
      el("span", { class: "label-size", text: size }),
      opacity,
    );
    this.rows.set(v, { item, name: l.name.toLowerCase(), soloButton });
    return item;
  }

  private edit(v: number, change: Partial<LabelEdit>, interactive: boolean): void {
    Object.assign(this.state.get(v)!, change);
    this.touched.add(v);
    this.send(interactive);
  }

  private toggleSolo(v: number): void {
    this.solo = this.solo === v ? 0 : v;
    for (const [value, r] of this.rows) r.soloButton.classList.toggle("active", value === this.solo);
    this.send(false);
  }

  private filter(text: string): void {
    const q = text.trim().toLowerCase();
    for (const r of this.rows.values()) r.item.classList.toggle("hidden", q !== "" && !r.name.includes(q));
  }

  private send(interactive: boolean): void {
    this.on.change(this.json(), interactive);
    // The label under the resting pointer may have changed (hidden, solo): ask again.
    if (!interactive && this.pickedPixel) this.on.pick(...this.pickedPixel);
  }
}

/** The panel, if the volume has labels. */
export function labelPanel(info: Info, on: LabelEvents): LabelPanel | null {
  return info.labels ? new LabelPanel(info.labels, on) : null;
}
