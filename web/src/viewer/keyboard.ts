// Keyboard shortcuts (not while typing in a field); the help panel lists them.

import { StandardView } from "../camera/trackball";
import { el } from "./dom";

/** What the keys do; the page wires each to its control. */
export interface KeyActions {
  view(v: StandardView): void;
  reset(): void;
  /** Rotate by (dx, dy) degrees. */
  rotate(dx: number, dy: number): void;
  /** Roll by `degrees`. */
  roll(degrees: number): void;
  zoom(factor: number): void;
  nextBlend(): void;
  toggleShading(): void;
  toggleProjection(): void;
  nextQuality(): void;
  toggleClipPlane(): void;
  toggleHelp(): void;
  save(): void;
}

const VIEWS: Record<string, StandardView> = { a: "A", p: "P", l: "L", r: "R", s: "S", i: "I" };
/** Degrees per arrow or roll key. */
const STEP_DEG = 10;
const ZOOM_STEP = 1.2;

/** The keys without modifiers, and what each does. */
function plainKeys(act: KeyActions): Record<string, () => void> {
  const keys: Record<string, () => void> = {
    "0": act.reset,
    Home: act.reset,
    ArrowLeft: () => act.rotate(-STEP_DEG, 0),
    ArrowRight: () => act.rotate(STEP_DEG, 0),
    ArrowUp: () => act.rotate(0, -STEP_DEG),
    ArrowDown: () => act.rotate(0, STEP_DEG),
    ",": () => act.roll(-STEP_DEG),
    ".": () => act.roll(STEP_DEG),
    "+": () => act.zoom(ZOOM_STEP),
    "=": () => act.zoom(ZOOM_STEP),
    "-": () => act.zoom(1 / ZOOM_STEP),
    _: () => act.zoom(1 / ZOOM_STEP),
    m: act.nextBlend,
    h: act.toggleShading,
    o: act.toggleProjection,
    q: act.nextQuality,
    c: act.toggleClipPlane,
    "?": act.toggleHelp,
  };
  for (const [k, v] of Object.entries(VIEWS)) keys[k] = () => act.view(v);
  return keys;
}

export function bindKeys(act: KeyActions): void {
  const keys = plainKeys(act);
  document.addEventListener("keydown", (e) => {
    const t = e.target as HTMLElement;
    if (t.closest("input, select, textarea")) return;
    if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === "s") {
      e.preventDefault();
      act.save();
      return;
    }
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    const run = Object.hasOwn(keys, e.key) ? keys[e.key] : undefined;
    if (!run) return;
    run();
    e.preventDefault();
  });
}

/** The "?" panel: every gesture and key. */
export function helpPanel(): HTMLElement {
  const rows = [
    ["drag", "rotate"],
    ["shift/right-drag", "pan"],
    ["wheel", "zoom"],
    ["a p l r s i", "standard views"],
    ["0", "reset view"],
    ["← → ↑ ↓", "rotate 10°"],
    [", .", "roll 10°"],
    ["+ −", "zoom"],
    ["m", "next blend mode"],
    ["h", "shading on/off"],
    ["o", "orthographic/perspective"],
    ["q", "next quality"],
    ["c", "clip plane on/off"],
    ["Ctrl+S", "save PNG"],
    ["?", "this help"],
  ];
  return el(
    "div",
    { class: "help hidden", id: "help" },
    el("h2", { text: "Keyboard" }),
    el("dl", {}, ...rows.flatMap(([k, v]) => [el("dt", { text: k }), el("dd", { text: v })])),
  );
}
