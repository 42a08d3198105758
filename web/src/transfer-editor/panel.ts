// The "Transfer function" section: the preset list (brickcast's and 3D
// Slicer's, in two groups, each preset's description as its tooltip), the
// editor over the histogram, and a grey window/level ramp. Which preset a
// blend mode starts from is the server's rule (`default_presets` of
// /api/info, core's `presets::default_for`), not the page's; a function the
// user edited stays. A preset's (or a loaded file's) shading and lighting go
// to the rendering controls (`material`) before the function is sent.

import { Blend, Info, Preset, TransferJson } from "../api/protocol";
import { button, el, row } from "../viewer/dom";
import { TransferEditor, windowRamp } from "./editor";

export interface TransferEvents {
  /** The function changed; `interactive` while a gesture lasts. */
  change(tf: TransferJson, interactive: boolean): void;
  /** A preset or a file was chosen: its shading and lighting apply (before `change`). */
  material(tf: TransferJson): void;
}

const GROUPS: [Preset["origin"], string][] = [
  ["brickcast", "brickcast"],
  ["slicer", "3D Slicer"],
];

export class TransferPanel {
  /** The section's contents, in order. */
  readonly elements: HTMLElement[];
  private name: string;
  private current: TransferJson;
  private presetSelect: HTMLSelectElement;
  private customOption: HTMLOptionElement;
  private editor: TransferEditor;

  constructor(
    private info: Info,
    private presets: Preset[],
    private on: TransferEvents,
  ) {
    this.name = info.default_preset;
    this.current = presets.find((p) => p.name === this.name)?.tf ?? presets[0].tf;
    this.customOption = el("option", { value: "custom", text: "custom" });
    this.presetSelect = this.presetList();
    this.describe();
    const editorHost = el("div", { class: "tf-host" });
    this.editor = new TransferEditor(editorHost, info.histogram, this.current, (next, interactive) => {
      this.current = next;
      this.markCustom();
      this.on.change(next, interactive);
    });
    this.elements = [
      row("Preset", this.presetSelect),
      editorHost,
      this.windowLevel(),
      el("p", { class: "hint", text: "drag points · click to add · right-click to remove · alt-drag: window/level" }),
    ];
  }

  /** The current transfer function. */
  get tf(): TransferJson {
    return this.current;
  }

  /** The current preset's name, "custom" once edited, or the loaded file's name. */
  get label(): string {
    return this.name === "custom" ? this.customOption.text : this.name;
  }

  /** Applies a function read from a file (`label`: the file or the volume property it came from). */
  load(tf: TransferJson, label: string): void {
    this.current = tf;
    this.editor.value = tf;
    this.markCustom(label);
    this.on.material(tf);
    this.on.change(tf, false);
  }

  /** The preset list: one group per origin, and "custom". */
  private presetList(): HTMLSelectElement {
    const s = el("select", { id: "preset", title: "transfer-function preset" });
    for (const [origin, label] of GROUPS) {
      const group = el("optgroup", { label });
      for (const p of this.presets.filter((q) => q.origin === origin)) {
        group.append(el("option", { value: p.name, text: p.name, title: p.description }));
      }
      if (group.children.length) s.append(group);
    }
    s.append(this.customOption);
    s.value = this.name;
    s.addEventListener("change", () => {
      if (this.choose(s.value)) this.on.change(this.current, false);
    });
    return s;
  }

  /** The list's tooltip: the chosen preset's description. */
  private describe(): void {
    const p = this.presets.find((q) => q.name === this.name);
    this.presetSelect.title = p ? `${p.name}: ${p.description}` : "transfer-function preset (edited or loaded)";
  }

  /**
   * The blend mode went from `from` to `to`: a preset follows the new mode's
   * default when that differs from the old mode's (composite ↔ projections).
   * Returns whether the function changed (the caller sends it).
   */
  followBlend(from: Blend, to: Blend): boolean {
    const d = this.info.default_presets;
    return this.name !== "custom" && d[from] !== d[to] && this.choose(d[to]);
  }

  /** Switches to preset `name`, if it exists. */
  private choose(name: string): boolean {
    const p = this.presets.find((q) => q.name === name);
    if (!p) return false;
    this.name = name;
    this.presetSelect.value = name;
    this.describe();
    this.current = p.tf;
    this.editor.value = p.tf;
    this.on.material(p.tf);
    return true;
  }

  /** An edited function keeps the label of the file it came from, if any. */
  private markCustom(label?: string): void {
    if (label !== undefined) this.customOption.text = label;
    else if (this.name !== "custom") this.customOption.text = "custom";
    this.name = "custom";
    this.presetSelect.value = "custom";
    this.describe();
  }

  /** W / L inputs over the value range and the button that applies them as a grey ramp. */
  private windowLevel(): HTMLElement {
    const [vlo, vhi] = this.info.value_range;
    const wInput = el("input", { type: "number", id: "window", value: Math.round(vhi - vlo), step: 10, title: "window width" });
    const lInput = el("input", { type: "number", id: "level", value: Math.round((vlo + vhi) / 2), step: 10, title: "window level" });
    const apply = () => {
      this.current = windowRamp(Number(wInput.value), Number(lInput.value));
      this.editor.value = this.current;
      this.markCustom();
      this.on.change(this.current, false);
    };
    wInput.addEventListener("change", apply);
    lInput.addEventListener("change", apply);
    return el("div", { class: "wl" }, el("span", { class: "row-label", text: "W / L" }), wInput, lInput, button("Ramp", "grey ramp over the window", apply));
  }
}
