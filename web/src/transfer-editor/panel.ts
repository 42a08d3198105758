// The "Transfer function" section: the preset list, the editor over the
// histogram, and a grey window/level ramp. Which preset a blend mode starts
// from is the server's rule (`default_presets` of /api/info, core's
// `presets::default_for`), not the page's; a function the user edited stays.

import { Blend, Info, Preset, TransferJson } from "../api/protocol";
import { button, el, row, select } from "../viewer/dom";
import { TransferEditor, windowRamp } from "./editor";

export class TransferPanel {
  /** The section's contents, in order. */
  readonly elements: HTMLElement[];
  private name: string;
  private current: TransferJson;
  private presetSelect: HTMLSelectElement;
  private editor: TransferEditor;

  constructor(
    private info: Info,
    private presets: Preset[],
    /** The user changed the function; `interactive` while a gesture lasts. */
    private onChange: (tf: TransferJson, interactive: boolean) => void,
  ) {
    this.name = info.default_preset;
    this.current = presets.find((p) => p.name === this.name)?.tf ?? presets[0].tf;
    const options = [...presets.map((p) => [p.name, p.name] as [string, string]), ["custom", "custom"] as [string, string]];
    this.presetSelect = select("preset", options, this.name, (name) => {
      if (this.choose(name)) this.onChange(this.current, false);
    });
    this.presetSelect.title = "transfer-function preset";
    const editorHost = el("div", { class: "tf-host" });
    this.editor = new TransferEditor(editorHost, info.histogram, this.current, (next, interactive) => {
      this.current = next;
      this.markCustom();
      this.onChange(next, interactive);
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
    this.current = p.tf;
    this.editor.value = p.tf;
    return true;
  }

  private markCustom(): void {
    this.name = "custom";
    this.presetSelect.value = "custom";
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
      this.onChange(this.current, false);
    };
    wInput.addEventListener("change", apply);
    lInput.addEventListener("change", apply);
    return el("div", { class: "wl" }, el("span", { class: "row-label", text: "W / L" }), wInput, lInput, button("Ramp", "grey ramp over the window", apply));
  }
}
