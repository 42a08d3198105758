// The load's warnings (`/api/info`'s `warnings`, e.g. DICOM files of the
// series folder that could not be read): a banner above the image naming
// each one, so that a volume with missing slices never looks whole.

import { button, el } from "./dom";

/** The prefix of brickcast-io's warning notes (`brickcast_io::WARNING`). */
const PREFIX = /^warning:\s*/i;

/** The banner, or `null` when the load had no warnings. */
export function warningBanner(warnings: string[]): HTMLElement | null {
  if (warnings.length === 0) return null;
  const title = warnings.length === 1 ? "Warning: this volume may be incomplete" : `${warnings.length} warnings: this volume may be incomplete`;
  const banner = el(
    "div",
    { class: "warnings", id: "warnings", role: "alert" },
    el("div", { class: "warnings-text" }, el("strong", { text: title }), el("ul", {}, ...warnings.map((w) => el("li", { text: w.replace(PREFIX, "") })))),
  );
  banner.append(button("×", "hide these warnings", () => banner.remove(), { class: "warnings-close" }));
  return banner;
}
