// brickcast view: the page. Fetches the volume's info and the presets,
// builds the panel, and keeps the server told of the state (camera, transfer
// function, rendering options, clipping, canvas size) over one WebSocket.

import { Connection, Status } from "./api/connection";
import { Blend, ClippingJson, FrameHeader, Info, Preset, RenderJson, Sections, TransferJson, fetchJson } from "./api/protocol";
import { StandardView, STANDARD_VIEWS, Trackball } from "./camera/trackball";
import { TransferEditor, windowRamp } from "./transfer-editor/editor";
import { ImageCanvas } from "./viewer/canvas";
import { ClippingControls } from "./viewer/clipping";
import { button, checkbox, el, row, section, select } from "./viewer/dom";

/** Page background, also the colour behind the volume in frames. */
const BACKGROUND: [number, number, number] = [0.043, 0.047, 0.059];

type Quality = "fast" | "normal" | "fine";
/** Sample distance as a multiple of the default (half the smallest spacing). */
const QUALITY: Record<Quality, number> = { fast: 2, normal: 1, fine: 0.5 };

/** What the end-to-end test (and a curious user, in the console) can read. */
interface Debug {
  /** Recent frame headers, with the page time (ms) they arrived. */
  frames: (FrameHeader & { t: number })[];
  drawn: number;
  firstFrameMs: number | null;
  errors: string[];
  status: Status;
}

declare global {
  interface Window {
    brickcast: Debug;
  }
}

async function main(): Promise<void> {
  const debug: Debug = { frames: [], drawn: 0, firstFrameMs: null, errors: [], status: "connecting" };
  window.brickcast = debug;
  const [info, presets] = await Promise.all([fetchJson<Info>("/api/info"), fetchJson<Preset[]>("/api/presets")]);

  const camera = new Trackball();
  let quality: Quality = "normal";
  const render: RenderJson = { blend: "composite", shading: true, sample_distance: null, background: BACKGROUND };
  let presetName = info.default_preset;
  let tf: TransferJson = presets.find((p) => p.name === presetName)?.tf ?? presets[0].tf;

  // Layout: the image on the left, the panel on the right.
  const viewport = el("div", { class: "viewport", id: "viewport" });
  const toast = el("div", { class: "toast", role: "status" });
  const statusDot = el("span", { class: "status connecting", title: "connection" });
  const frameInfo = el("dl", { class: "frame-info" });
  const help = el("div", { class: "help hidden", id: "help" });
  const panel = el("aside", { class: "panel" });
  document.body.append(el("main", { class: "app" }, el("div", { class: "stage" }, viewport, toast, help), panel));

  let canvas: ImageCanvas;
  let conn: Connection;
  const sections = (): Sections => ({
    size: canvas.size(),
    view: camera.json(),
    tf,
    render,
    clipping: clipping.value(),
    jpeg_quality: info.jpeg_quality,
  });
  const sendView = (interactive: boolean) => conn.update({ view: camera.json() }, interactive);
  const sendRender = () => conn.update({ render: { ...render } }, false);

  canvas = new ImageCanvas(viewport, camera, sendView, (w, h) => conn?.update({ size: [w, h] }, false));

  // Transfer function.
  const editorHost = el("div", { class: "tf-host" });
  const presetSelect = select(
    "preset",
    [...presets.map((p) => [p.name, p.name] as [string, string]), ["custom", "custom"]],
    presetName,
    (name) => {
      const p = presets.find((q) => q.name === name);
      if (!p) return;
      presetName = name;
      tf = p.tf;
      editor.value = tf;
      conn.update({ tf }, false);
    },
  );
  presetSelect.title = "transfer-function preset";
  const editor = new TransferEditor(editorHost, info.histogram, tf, (next, interactive) => {
    tf = next;
    if (presetName !== "custom") {
      presetName = "custom";
      presetSelect.value = "custom";
    }
    conn.update({ tf }, interactive);
  });
  const [vlo, vhi] = info.value_range;
  const wInput = el("input", { type: "number", id: "window", value: Math.round(vhi - vlo), step: 10, title: "window width" });
  const lInput = el("input", { type: "number", id: "level", value: Math.round((vlo + vhi) / 2), step: 10, title: "window level" });
  const applyWindow = () => {
    tf = windowRamp(Number(wInput.value), Number(lInput.value));
    editor.value = tf;
    presetName = "custom";
    presetSelect.value = "custom";
    conn.update({ tf }, false);
  };
  wInput.addEventListener("change", applyWindow);
  lInput.addEventListener("change", applyWindow);

  // Rendering options.
  const blendSelect = select<Blend>(
    "blend",
    [
      ["composite", "composite"],
      ["mip", "MIP"],
      ["minip", "MinIP"],
      ["average", "average"],
    ],
    render.blend,
    (b) => setBlend(b),
  );
  // As `brickcast render`: projections default to a grey ramp, composite to the volume's preset
  // (a function the user edited stays).
  const setBlend = (b: Blend) => {
    const wasComposite = render.blend === "composite";
    render.blend = b;
    blendSelect.value = b;
    if (presetName !== "custom" && wasComposite !== (b === "composite")) {
      const ct = info.modality === "CT" || info.value_range[0] < -500;
      const name = b === "composite" ? info.default_preset : ct ? "ct-gray" : "gray";
      const p = presets.find((q) => q.name === name);
      if (p) {
        presetName = name;
        presetSelect.value = name;
        tf = p.tf;
        editor.value = tf;
        conn.update({ tf, render: { ...render } }, false);
        return;
      }
    }
    sendRender();
  };
  const shadingBox = checkbox("shading", render.shading, (v) => {
    render.shading = v;
    sendRender();
  });
  const projectionSelect = select(
    "projection",
    [
      ["orthographic", "orthographic"],
      ["perspective", "perspective"],
    ],
    camera.projection,
    (p) => {
      camera.projection = p;
      sendView(false);
    },
  );
  const setQuality = (q: Quality) => {
    quality = q;
    qualitySelect.value = q;
    render.sample_distance = q === "normal" ? null : info.default_sample_distance * QUALITY[q];
    sendRender();
  };
  const qualitySelect = select<Quality>(
    "quality",
    [
      ["fast", "fast (1 sample / voxel)"],
      ["normal", "normal (2 / voxel)"],
      ["fine", "fine (4 / voxel)"],
    ],
    quality,
    setQuality,
  );

  // Clipping.
  const clipping = new ClippingControls(info.world_bounds, () => camera.direction(), (c: ClippingJson, interactive) =>
    conn.update({ clipping: c }, interactive),
  );

  // Stills.
  const stillScale = select(
    "still-scale",
    [
      ["1", "1×"],
      ["2", "2×"],
    ],
    "1",
    () => {},
  );
  const saveButton = button("Save PNG", "render a full-quality still and download it (Ctrl+S)", () => savePng());
  saveButton.id = "save-png";
  const savePng = async () => {
    const k = Number(stillScale.value);
    const [w, h] = canvas.size();
    const size: [number, number] = [Math.min(info.max_edge, w * k), Math.min(info.max_edge, h * k)];
    saveButton.disabled = true;
    saveButton.textContent = "Rendering…";
    try {
      const { image } = await conn.still(size);
      const a = el("a", { href: URL.createObjectURL(image), download: `brickcast-${info.name.replace(/[^\w.-]+/g, "_")}.png` });
      document.body.append(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(a.href), 10_000);
    } finally {
      saveButton.disabled = false;
      saveButton.textContent = "Save PNG";
    }
  };

  const setView = (v: StandardView) => {
    camera.standard(v);
    sendView(false);
  };
  const reset = () => {
    camera.reset();
    sendView(false);
  };

  // The panel.
  const fmt = (v: number[], d = 2) => v.map((x) => +x.toFixed(d)).join(" × ");
  const volumeInfo = el(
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
  panel.append(
    el("header", { class: "panel-header" }, el("h1", { text: "brickcast" }), statusDot, button("?", "keyboard shortcuts (?)", () => toggleHelp())),
    section(
      "View",
      el(
        "div",
        { class: "buttons views" },
        ...(Object.keys(STANDARD_VIEWS) as StandardView[]).map((v) =>
          button(v, `${STANDARD_VIEWS[v].label} view (${v.toLowerCase()})`, () => setView(v), { id: `view-${v}` }),
        ),
        button("Reset", "reset the camera (0)", reset, { id: "reset" }),
      ),
      row("Projection", projectionSelect),
    ),
    section(
      "Transfer function",
      row("Preset", presetSelect),
      editorHost,
      el("div", { class: "wl" }, el("span", { class: "row-label", text: "W / L" }), wInput, lInput, button("Ramp", "grey ramp over the window", applyWindow)),
      el("p", { class: "hint", text: "drag points · click to add · right-click to remove · alt-drag: window/level" }),
    ),
    section("Rendering", row("Mode", blendSelect), row("Shading", shadingBox), row("Quality", qualitySelect), el("div", { class: "buttons" }, saveButton, stillScale)),
    section("Crop & clip", clipping.element),
    section("Info", volumeInfo, frameInfo),
  );

  help.append(
    el("h2", { text: "Keyboard" }),
    el(
      "dl",
      {},
      ...[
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
      ].flatMap(([k, v]) => [el("dt", { text: k }), el("dd", { text: v })]),
    ),
  );
  const toggleHelp = () => help.classList.toggle("hidden");

  // Server messages.
  let toastTimer = 0;
  const showError = (m: string) => {
    debug.errors.push(m);
    toast.textContent = m;
    toast.classList.add("visible");
    clearTimeout(toastTimer);
    toastTimer = window.setTimeout(() => toast.classList.remove("visible"), 5000);
  };
  const showFrame = (h: FrameHeader) => {
    const cut = h.interactive ? ` · cut ×${h.scale.toFixed(2)}${h.step > 1 ? `, step ×${h.step.toFixed(1)}` : ""}` : "";
    frameInfo.replaceChildren(
      el("dt", { text: "frame" }),
      el("dd", { id: "info-frame", text: `${h.width} × ${h.height}${cut}` }),
      el("dt", { text: "ms/frame" }),
      el("dd", { id: "info-ms", text: `${h.render_ms.toFixed(1)} render + ${h.encode_ms.toFixed(1)} encode` }),
      el("dt", { text: "fps" }),
      el("dd", { id: "info-fps", text: h.fps > 0 ? h.fps.toFixed(1) : "–" }),
      el("dt", { text: "sampling" }),
      el("dd", { text: `${h.sample_distance.toFixed(3)} mm` }),
    );
  };
  conn = new Connection(`ws://${location.host}/ws`, sections, {
    frame: (h, image) => {
      debug.frames.push({ ...h, t: performance.now() });
      if (debug.frames.length > 1000) debug.frames.shift();
      void canvas.show(h, image).then((drawn) => {
        if (!drawn) return;
        debug.drawn++;
        if (debug.firstFrameMs === null) debug.firstFrameMs = performance.now();
        showFrame(h);
      });
    },
    error: showError,
    status: (s) => {
      debug.status = s;
      statusDot.className = `status ${s}`;
      statusDot.title = `connection: ${s}`;
    },
  });

  // Keyboard shortcuts (not while typing in a field).
  document.addEventListener("keydown", (e) => {
    const t = e.target as HTMLElement;
    if (t.closest("input, select, textarea")) return;
    const [, h] = canvas.size();
    const deg = (d: number) => (h * d) / 180;
    if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === "s") {
      e.preventDefault();
      void savePng();
      return;
    }
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    const k = e.key;
    const views: Record<string, StandardView> = { a: "A", p: "P", l: "L", r: "R", s: "S", i: "I" };
    const blends: Blend[] = ["composite", "mip", "minip", "average"];
    const qualities: Quality[] = ["fast", "normal", "fine"];
    if (views[k]) setView(views[k]);
    else if (k === "0" || k === "Home") reset();
    else if (k === "ArrowLeft") camera.rotate(-deg(10), 0, h), sendView(false);
    else if (k === "ArrowRight") camera.rotate(deg(10), 0, h), sendView(false);
    else if (k === "ArrowUp") camera.rotate(0, -deg(10), h), sendView(false);
    else if (k === "ArrowDown") camera.rotate(0, deg(10), h), sendView(false);
    else if (k === ",") camera.roll((-10 * Math.PI) / 180), sendView(false);
    else if (k === ".") camera.roll((10 * Math.PI) / 180), sendView(false);
    else if (k === "+" || k === "=") camera.zoomAt(1.2, ...center()), sendView(false);
    else if (k === "-" || k === "_") camera.zoomAt(1 / 1.2, ...center()), sendView(false);
    else if (k === "m") setBlend(blends[(blends.indexOf(render.blend) + 1) % blends.length]);
    else if (k === "h") {
      render.shading = !render.shading;
      shadingBox.checked = render.shading;
      sendRender();
    } else if (k === "o") {
      camera.projection = camera.projection === "orthographic" ? "perspective" : "orthographic";
      projectionSelect.value = camera.projection;
      sendView(false);
    } else if (k === "q") setQuality(qualities[(qualities.indexOf(quality) + 1) % qualities.length]);
    else if (k === "c") clipping.togglePlane();
    else if (k === "?") toggleHelp();
    else return;
    e.preventDefault();
  });
  const center = (): [number, number, number, number] => {
    const [w, h] = canvas.size();
    return [w / 2, h / 2, w, h];
  };
}

main().catch((e: unknown) => {
  document.body.append(el("pre", { class: "fatal", text: `brickcast view failed to start: ${String(e)}` }));
  throw e;
});
