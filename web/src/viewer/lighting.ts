// The lighting sliders: ambient, diffuse, specular (0–1) and specular
// power (1–128), VTK's ranges (the server checks them: /api/info's
// `max_lighting`). What they hold overrides the transfer function's
// lighting; choosing a preset or loading a file sets them to its values.

import { Lighting } from "../api/protocol";
import { el, row } from "./dom";

type Key = keyof Lighting;

const FIELDS: [Key, string, number, number, number][] = [
  // key, label, min, VTK's max, step
  ["ambient", "Ambient", 0, 1, 0.01],
  ["diffuse", "Diffuse", 0, 1, 0.01],
  ["specular", "Specular", 0, 1, 0.01],
  ["specular_power", "Spec. power", 1, 128, 1],
];

export class LightingControls {
  /** One row per coefficient. */
  readonly rows: HTMLElement[];
  private inputs = new Map<Key, { range: HTMLInputElement; readout: HTMLElement }>();
  private current: Lighting;

  constructor(
    initial: Lighting,
    /** [largest coefficient, largest power] the server accepts. */
    max: [number, number],
    /** The user moved a slider; `interactive` while it is dragged. */
    private onChange: (l: Lighting, interactive: boolean) => void,
  ) {
    this.current = { ...initial };
    this.rows = FIELDS.map(([key, label, min, vtkMax, step]) => {
      const hi = Math.min(vtkMax, key === "specular_power" ? max[1] : max[0]);
      const range = el("input", { type: "range", id: `light-${key.replace("_", "-")}`, min, max: hi, step, title: `${label.toLowerCase()} (${min}–${hi})` });
      const readout = el("span", { class: "readout" });
      this.inputs.set(key, { range, readout });
      const changed = (interactive: boolean) => {
        this.current = { ...this.current, [key]: Number(range.value) };
        readout.textContent = fmt(key, this.current[key]);
        this.onChange(this.current, interactive);
      };
      range.addEventListener("input", () => changed(true));
      range.addEventListener("change", () => changed(false));
      return row(label, range, readout);
    });
    this.show();
  }

  get value(): Lighting {
    return this.current;
  }

  /** Sets the sliders (without reporting a change). */
  set value(l: Lighting) {
    this.current = { ...l };
    this.show();
  }

  private show(): void {
    for (const [key, { range, readout }] of this.inputs) {
      range.value = String(this.current[key]);
      readout.textContent = fmt(key, this.current[key]);
    }
  }
}

function fmt(key: Key, v: number): string {
  return key === "specular_power" ? v.toFixed(0) : v.toFixed(2);
}
