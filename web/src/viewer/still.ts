// "Save PNG": a full-quality still of the current state at 1× or 2× the
// canvas size (at most the server's largest edge), downloaded as a file.

import { FrameHeader, Info } from "../api/protocol";
import { button, download, fileStem, select } from "./dom";

export class StillControls {
  readonly saveButton: HTMLButtonElement;
  readonly scale: HTMLSelectElement;

  constructor(
    private info: Info,
    /** The canvas size, CSS pixels. */
    private size: () => [number, number],
    /** Renders a still of this size. */
    private still: (size: [number, number]) => Promise<{ header: FrameHeader; image: Blob }>,
  ) {
    const scales: ["1" | "2", string][] = [
      ["1", "1×"],
      ["2", "2×"],
    ];
    this.scale = select("still-scale", scales, "1", () => {});
    this.saveButton = button("Save PNG", "render a full-quality still and download it (Ctrl+S)", () => void this.save());
    this.saveButton.id = "save-png";
  }

  async save(): Promise<void> {
    const k = Number(this.scale.value);
    const [w, h] = this.size();
    const size: [number, number] = [Math.min(this.info.max_edge, w * k), Math.min(this.info.max_edge, h * k)];
    const b = this.saveButton;
    b.disabled = true;
    b.textContent = "Rendering…";
    try {
      const { image } = await this.still(size);
      download(image, `brickcast-${fileStem(this.info.name)}.png`);
    } finally {
      b.disabled = false;
      b.textContent = "Save PNG";
    }
  }
}
