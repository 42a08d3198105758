// brickcast view: the page. Fetches the volume's info and the presets,
// builds the panel from the controls of each concept (camera, transfer
// function, rendering, clipping, stills), and keeps the server told of the
// state over one WebSocket. This file only wires them together.

import { Connection } from "./api/connection";
import { Info, Preset, Sections, TransferJson, Vec3, fetchJson } from "./api/protocol";
import { StandardView, STANDARD_VIEWS, Trackball } from "./camera/trackball";
import { TransferFiles } from "./transfer-editor/files";
import { TransferPanel } from "./transfer-editor/panel";
import { ImageCanvas } from "./viewer/canvas";
import { ClippingControls } from "./viewer/clipping";
import { button, el, row, section } from "./viewer/dom";
import { KeyActions, bindKeys, helpPanel } from "./viewer/keyboard";
import { LabelPanel, labelPanel } from "./viewer/labels";
import { RenderingControls } from "./viewer/rendering";
import { StatusView, volumeInfo } from "./viewer/status";
import { StillControls } from "./viewer/still";
import { warningBanner } from "./viewer/warnings";

/** Page background, also the colour behind the volume in frames. */
const BACKGROUND: Vec3 = [0.043, 0.047, 0.059];

/** Every control of the page, built before the connection exists. */
interface Controls {
  camera: Trackball;
  canvas: ImageCanvas;
  transfer: TransferPanel;
  files: TransferFiles;
  rendering: RenderingControls;
  clipping: ClippingControls;
  still: StillControls;
  /** Only when the volume has a label map. */
  labels: LabelPanel | null;
}

/** The controls; `conn()` is the connection, which is opened after them. */
function buildControls(info: Info, presets: Preset[], viewport: HTMLElement, status: StatusView, conn: () => Connection): Controls {
  const camera = new Trackball();
  const sendView = (interactive: boolean) => conn().update({ view: camera.json() }, interactive);
  const canvas = new ImageCanvas(viewport, camera, sendView, (w, h) => conn()?.update({ size: [w, h] }, false));
  const render = () => ({ ...rendering.render });
  const rendering: RenderingControls = new RenderingControls(camera, info, BACKGROUND, {
    render: () => conn().update({ render: render() }, false),
    lighting: (interactive) => conn().update({ render: render() }, interactive),
    view: () => sendView(false),
    // Projections and composite start from different presets: the new mode's goes out with it.
    blend: (from) => {
      const followed = transfer.followBlend(from, rendering.render.blend);
      conn().update(followed ? { tf: transfer.tf, render: render() } : { render: render() }, false);
    },
  });
  // A preset's shading and lighting go out with it.
  const transfer = new TransferPanel(info, presets, {
    change: (tf: TransferJson, interactive) => conn().update({ tf, render: render() }, interactive),
    material: (tf) => rendering.applyMaterial(tf),
  });
  const files = new TransferFiles(info, {
    current: () => ({ tf: { ...transfer.tf, shading: rendering.render.shading, lighting: { ...rendering.render.lighting } }, name: transfer.label }),
    loaded: (tf, label) => transfer.load(tf, label),
    error: (m) => status.error(m),
  });
  rendering.applyMaterial(transfer.tf);
  const clipping = new ClippingControls(info.world_bounds, () => camera.direction(), (c, interactive) => conn().update({ clipping: c }, interactive));
  const still = new StillControls(info, () => canvas.size(), (size) => conn().still(size));
  const labels = labelPanel(info, {
    change: (l, interactive) => conn().update({ labels: l }, interactive),
    pick: (x, y) => conn().pick(x, y),
  });
  if (labels) {
    labels.watch(canvas.canvas);
    viewport.append(labels.readout);
  }
  return { camera, canvas, transfer, files, rendering, clipping, still, labels };
}

/** Fills the panel on the right: one section per concept. */
function fillPanel(panel: HTMLElement, c: Controls, info: Info, status: StatusView, toggleHelp: () => void, act: KeyActions): void {
  const views = (Object.keys(STANDARD_VIEWS) as StandardView[]).map((v) =>
    button(v, `${STANDARD_VIEWS[v].label} view (${v.toLowerCase()})`, () => act.view(v), { id: `view-${v}` }),
  );
  const r = c.rendering;
  panel.append(
    el("header", { class: "panel-header" }, el("h1", { text: "brickcast" }), status.dot, button("?", "keyboard shortcuts (?)", toggleHelp)),
    section("View", el("div", { class: "buttons views" }, ...views, button("Reset", "reset the camera (0)", act.reset, { id: "reset" })), row("Projection", r.projectionSelect)),
    section("Transfer function", ...c.transfer.elements, ...c.files.elements),
    ...(c.labels ? [Object.assign(section("Labels", ...c.labels.elements), { id: "label-panel" })] : []),
    section(
      "Rendering",
      row("Mode", r.blendSelect),
      row("Shading", r.shadingBox),
      ...r.lighting.rows,
      row("Quality", r.qualitySelect),
      row("Voxels", r.interpolationSelect),
      el("div", { class: "buttons" }, c.still.saveButton, c.still.scale),
    ),
    section("Crop & clip", c.clipping.element),
    section("Info", volumeInfo(info), status.frameInfo),
  );
}

/** What the keys and the view buttons do. */
function actions(c: Controls, sendView: () => void, toggleHelp: () => void): KeyActions {
  const { camera, canvas, rendering } = c;
  // Pixels of trackball drag per degree at the canvas's height.
  const px = (deg: number) => (canvas.size()[1] * deg) / 180;
  // Moves the camera, then sends the view.
  const move = (f: () => void) => {
    f();
    sendView();
  };
  return {
    view: (v) => move(() => camera.standard(v)),
    reset: () => move(() => camera.reset()),
    rotate: (dx, dy) => move(() => camera.rotate(px(dx), px(dy), canvas.size()[1])),
    roll: (deg) => move(() => camera.roll((deg * Math.PI) / 180)),
    zoom: (factor) => {
      const [w, h] = canvas.size();
      move(() => camera.zoomAt(factor, w / 2, h / 2, w, h));
    },
    nextBlend: () => rendering.nextBlend(),
    toggleShading: () => rendering.setShading(!rendering.render.shading),
    toggleProjection: () => rendering.toggleProjection(),
    nextQuality: () => rendering.nextQuality(),
    toggleClipPlane: () => c.clipping.togglePlane(),
    toggleHelp,
    save: () => void c.still.save(),
  };
}

async function main(): Promise<void> {
  const status = new StatusView();
  const [info, presets] = await Promise.all([fetchJson<Info>("/api/info"), fetchJson<Preset[]>("/api/presets")]);

  // Layout: the image on the left (the load's warnings above it), the panel on the right.
  const viewport = el("div", { class: "viewport", id: "viewport" });
  const help = helpPanel();
  const stage = el("div", { class: "stage" }, warningBanner(info.warnings), viewport, status.toast, help);
  const panel = el("aside", { class: "panel" });
  document.body.append(el("main", { class: "app" }, stage, panel));

  let conn: Connection | undefined;
  const c = buildControls(info, presets, viewport, status, () => conn!);
  const toggleHelp = () => help.classList.toggle("hidden");
  const act = actions(c, () => conn!.update({ view: c.camera.json() }, false), toggleHelp);
  fillPanel(panel, c, info, status, toggleHelp, act);

  const sections = (): Sections => ({
    size: c.canvas.size(),
    view: c.camera.json(),
    tf: c.transfer.tf,
    render: c.rendering.render,
    clipping: c.clipping.value(),
    jpeg_quality: info.jpeg_quality,
    ...(c.labels ? { labels: c.labels.json() } : {}),
  });
  status.debug.state = sections;
  conn = new Connection(`ws://${location.host}/ws`, sections, {
    frame: (h, image) => {
      status.received(h);
      void c.canvas.show(h, image).then((drawn) => drawn && status.drawn(h));
    },
    error: (m) => status.error(m),
    status: (s) => status.status(s),
    pick: (r) => c.labels?.picked(r),
  });
  bindKeys(act);
}

main().catch((e: unknown) => {
  document.body.append(el("pre", { class: "fatal", text: `brickcast view failed to start: ${String(e)}` }));
  throw e;
});
