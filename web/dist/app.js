// src/api/protocol.ts
function unpack(buf) {
  const n = new DataView(buf).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  const image = new Blob([new Uint8Array(buf, 4 + n)], { type: header.mime });
  return { header, image };
}
async function fetchJson(path) {
  const r = await fetch(path);
  if (!r.ok) throw new Error(`${path}: HTTP ${r.status}`);
  return await r.json();
}
async function postText(path, body) {
  const r = await fetch(path, { method: "POST", body, headers: { "content-type": "text/plain; charset=utf-8" } });
  const text = await r.text();
  if (!r.ok) throw new Error(text.trim() || `${path}: HTTP ${r.status}`);
  return text;
}

// src/api/connection.ts
var Connection = class {
  constructor(url, full, on) {
    this.url = url;
    this.full = full;
    this.on = on;
    this.open();
  }
  url;
  full;
  on;
  ws = null;
  pending = {};
  interactive = false;
  scheduled = false;
  seq = 0;
  retry = 250;
  stills = /* @__PURE__ */ new Map();
  lastPick = 0;
  /** Queues `sections`; `interactive` while the user drags. */
  update(sections, interactive) {
    Object.assign(this.pending, sections);
    this.interactive = interactive;
    if (!interactive) {
      this.flush();
      return;
    }
    if (!this.scheduled) {
      this.scheduled = true;
      if (document.hidden) setTimeout(() => this.flush(), 16);
      else requestAnimationFrame(() => this.flush());
    }
  }
  /** A full-quality PNG of the current state at `size`. */
  still(size) {
    this.flush();
    const seq = ++this.seq;
    this.send({ type: "still", seq, size });
    return new Promise((resolve) => this.stills.set(seq, resolve));
  }
  /** Asks which label is under pixel (x, y) of the frame; the answer goes to `on.pick`. */
  pick(x, y) {
    this.flush();
    const seq = ++this.seq;
    if (this.send({ type: "pick", seq, x, y })) this.lastPick = seq;
  }
  flush() {
    this.scheduled = false;
    if (Object.keys(this.pending).length === 0) return;
    if (!this.send({ type: "update", seq: ++this.seq, interactive: this.interactive, ...this.pending })) return;
    this.pending = {};
  }
  send(msg) {
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) return false;
    this.ws.send(JSON.stringify(msg));
    return true;
  }
  open() {
    const ws = new WebSocket(this.url);
    ws.binaryType = "arraybuffer";
    this.ws = ws;
    this.on.status("connecting");
    ws.onopen = () => {
      this.retry = 250;
      this.on.status("open");
      this.pending = this.full();
      this.interactive = false;
      this.flush();
    };
    ws.onmessage = (ev) => {
      if (typeof ev.data === "string") {
        const m = JSON.parse(ev.data);
        if (m.type === "error") this.on.error(m.message);
        else if (m.type === "pick" && m.seq === this.lastPick) this.on.pick(m);
        return;
      }
      const r = unpack(ev.data);
      const waiting = this.stills.get(r.header.seq);
      if (r.header.type === "still" && waiting) {
        this.stills.delete(r.header.seq);
        waiting(r);
      } else if (r.header.type === "frame") {
        this.on.frame(r.header, r.image);
      }
    };
    ws.onclose = () => {
      this.ws = null;
      this.on.status("closed");
      setTimeout(() => this.open(), this.retry);
      this.retry = Math.min(this.retry * 2, 5e3);
    };
  }
};

// src/camera/trackball.ts
function fromDopUp(dop, up) {
  const right = cross(dop, up);
  return [
    [right[0], dop[0], up[0]],
    [right[1], dop[1], up[1]],
    [right[2], dop[2], up[2]]
  ];
}
var STANDARD_VIEWS = {
  A: { label: "anterior", orientation: fromDopUp([0, 1, 0], [0, 0, 1]) },
  P: { label: "posterior", orientation: fromDopUp([0, -1, 0], [0, 0, 1]) },
  L: { label: "left", orientation: fromDopUp([-1, 0, 0], [0, 0, 1]) },
  R: { label: "right", orientation: fromDopUp([1, 0, 0], [0, 0, 1]) },
  // From above and below: anterior at the top of the image.
  S: { label: "superior", orientation: fromDopUp([0, 0, -1], [0, -1, 0]) },
  I: { label: "inferior", orientation: fromDopUp([0, 0, 1], [0, -1, 0]) }
};
function cross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}
function column(m, c) {
  return [m[0][c], m[1][c], m[2][c]];
}
function normalize(v) {
  const l = Math.hypot(v[0], v[1], v[2]);
  return l > 0 ? [v[0] / l, v[1] / l, v[2] / l] : v;
}
function rotation(axis, angle) {
  const [x, y, z] = normalize(axis);
  const c = Math.cos(angle);
  const s = Math.sin(angle);
  const t = 1 - c;
  return [
    [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
    [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
    [t * x * z - s * y, t * y * z + s * x, t * z * z + c]
  ];
}
function multiply(a, b) {
  const m = (r, c) => a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
  return [
    [m(0, 0), m(0, 1), m(0, 2)],
    [m(1, 0), m(1, 1), m(1, 2)],
    [m(2, 0), m(2, 1), m(2, 2)]
  ];
}
function orthonormalize(m) {
  const dop = normalize(column(m, 1));
  const u = column(m, 2);
  const d = u[0] * dop[0] + u[1] * dop[1] + u[2] * dop[2];
  const up = normalize([u[0] - d * dop[0], u[1] - d * dop[1], u[2] - d * dop[2]]);
  return fromDopUp(dop, up);
}
var Trackball = class {
  orientation = STANDARD_VIEWS.A.orientation;
  pan = [0, 0];
  zoom = 1;
  projection = "orthographic";
  reset() {
    this.orientation = STANDARD_VIEWS.A.orientation;
    this.pan = [0, 0];
    this.zoom = 1;
  }
  standard(v) {
    this.orientation = STANDARD_VIEWS[v].orientation;
    this.pan = [0, 0];
  }
  /** Turns by a drag of (dx, dy) pixels on a canvas `height` pixels tall (half a turn per height). */
  rotate(dx, dy, height) {
    const angle = Math.PI * Math.hypot(dx, dy) / Math.max(height, 1);
    if (angle === 0) return;
    const up = column(this.orientation, 2);
    const right = column(this.orientation, 0);
    const axis = [dx * up[0] + dy * right[0], dx * up[1] + dy * right[1], dx * up[2] + dy * right[2]];
    this.orientation = orthonormalize(multiply(rotation(axis, -angle), this.orientation));
  }
  /** Turns the camera about the viewing direction (positive: the image turns counter-clockwise). */
  roll(angle) {
    this.orientation = orthonormalize(multiply(rotation(column(this.orientation, 1), angle), this.orientation));
  }
  /** Moves the image with the cursor by (dx, dy) pixels. */
  panBy(dx, dy, height) {
    const k = 2 / Math.max(height, 1) / this.zoom;
    this.pan = [this.pan[0] - dx * k, this.pan[1] + dy * k];
  }
  /** Zooms by `factor`, keeping the point under (cx, cy) (canvas pixels) in place. */
  zoomAt(factor, cx, cy, width, height) {
    const z0 = this.zoom;
    const z1 = Math.min(100, Math.max(0.05, z0 * factor));
    const h2 = Math.max(height, 1) / 2;
    const c = [(cx - width / 2) / h2, -(cy - height / 2) / h2];
    this.pan = [this.pan[0] + c[0] * (1 / z0 - 1 / z1), this.pan[1] + c[1] * (1 / z0 - 1 / z1)];
    this.zoom = z1;
  }
  /** Direction of projection (world). */
  direction() {
    return column(this.orientation, 1);
  }
  json() {
    return { projection: this.projection, zoom: this.zoom, orientation: this.orientation, pan: this.pan, view_angle: 30 };
  }
};

// src/viewer/dom.ts
function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === void 0 || v === false) continue;
    if (k === "class") e.className = String(v);
    else if (k === "text") e.textContent = String(v);
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children) if (c !== null) e.append(c);
  return e;
}
function section(title, ...children) {
  return el("section", { class: "panel-section" }, el("h2", { text: title }), ...children);
}
function row(label, ...children) {
  return el("label", { class: "row" }, el("span", { class: "row-label", text: label }), ...children);
}
function select(id, options, value, onChange) {
  const s = el("select", { id });
  for (const [v, label] of options) s.append(el("option", { value: v, text: label }));
  s.value = value;
  s.addEventListener("change", () => onChange(s.value));
  return s;
}
function checkbox(id, checked, onChange) {
  const c = el("input", { id, type: "checkbox" });
  c.checked = checked;
  c.addEventListener("change", () => onChange(c.checked));
  return c;
}
function button(text, title, onClick, attrs = {}) {
  const b = el("button", { type: "button", title, text, ...attrs });
  b.addEventListener("click", onClick);
  return b;
}
var REVOKE_AFTER_MS = 1e4;
function download(blob, name) {
  const a = el("a", { href: URL.createObjectURL(blob), download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), REVOKE_AFTER_MS);
}
function fileStem(text) {
  return text.replace(/[^\w.-]+/g, "_");
}

// src/transfer-editor/files.ts
var TransferFiles = class {
  constructor(info, on) {
    this.info = info;
    this.on = on;
    this.fileInput = el("input", { type: "file", id: "tf-file", class: "hidden", accept: ".json,.vp,.xml,.mrml" });
    this.fileInput.addEventListener("change", () => {
      const f = this.fileInput.files?.[0];
      this.fileInput.value = "";
      if (f) this.report(this.load(f));
    });
    this.pick = el("select", { id: "tf-pick", title: "volume property of the loaded file" });
    this.pick.addEventListener("change", () => {
      const p = this.pending;
      if (p && this.pick.value) this.report(this.apply(p.name, p.text, this.pick.value));
    });
    this.pickRow = row("Property", this.pick);
    this.pickRow.classList.add("hidden");
    const save = (format, text, title) => button(text, title, () => this.report(this.save(format)), { id: `tf-save-${format === "json" ? "json" : "vp"}` });
    this.elements = [
      el(
        "div",
        { class: "buttons" },
        save("json", "Save JSON", "download the transfer function as brickcast JSON"),
        save("vp.json", "Save .vp.json", "download the transfer function as a 3D Slicer volume property"),
        button("Load…", "load a transfer function: brickcast .json, Slicer .vp.json, .vp or presets .xml", () => this.fileInput.click(), { id: "tf-load" }),
        this.fileInput
      ),
      this.pickRow
    ];
  }
  info;
  on;
  elements;
  fileInput;
  pick;
  pickRow;
  /** The MRML file whose volume properties `pick` lists. */
  pending = null;
  report(p) {
    p.catch((e) => this.on.error(e instanceof Error ? e.message : String(e)));
  }
  async save(format) {
    const { tf, name: label } = this.on.current();
    const name = label.replace(/\.(vp\.json|json|vp|xml|mrml)$/i, "") || "transfer-function";
    const q = new URLSearchParams({ format, name });
    const text = await postText(`/api/tf/export?${q}`, JSON.stringify(tf));
    download(new Blob([text], { type: "application/json" }), `${fileStem(name)}.${format}`);
  }
  async load(f) {
    const max = this.info.max_tf_file_bytes;
    if (f.size > max) throw new Error(`${f.name}: ${f.size} bytes is over the limit of ${max} for a transfer function`);
    const text = await f.text();
    this.pending = null;
    this.pickRow.classList.add("hidden");
    if (text.trimStart().startsWith("<")) {
      const names = JSON.parse(await postText("/api/tf/names", text).catch((e) => Promise.reject(new Error(`${f.name}: ${e.message}`))));
      if (names.length > 1) {
        this.offer(f.name, text, names);
        return;
      }
    }
    await this.apply(f.name, text, null);
  }
  /** Lists the volume properties of an MRML file; choosing one applies it. */
  offer(name, text, names) {
    this.pending = { name, text };
    this.pick.replaceChildren(el("option", { value: "", text: `${names.length} in ${name}: pick one` }), ...names.map((n) => el("option", { value: n, text: n })));
    this.pick.value = "";
    this.pickRow.classList.remove("hidden");
  }
  async apply(name, text, pick) {
    const q = new URLSearchParams({ name });
    if (pick) q.set("pick", pick);
    const tf = JSON.parse(await postText(`/api/tf/import?${q}`, text));
    this.on.loaded(tf, pick ?? name);
  }
};

// src/transfer-editor/editor.ts
var CURVE_H = 132;
var GAP = 6;
var BAR_H = 18;
var PAD = 6;
var HIT = 8;
var TransferEditor = class {
  constructor(parent, hist, tf, onChange) {
    this.hist = hist;
    this.onChange = onChange;
    this.tf = clone(tf);
    const max = Math.max(1, ...hist.counts);
    this.logCounts = hist.counts.map((c) => Math.log1p(c) / Math.log1p(max));
    this.canvas = document.createElement("canvas");
    this.canvas.className = "tf-canvas";
    this.canvas.setAttribute("aria-label", "transfer function editor");
    this.readout = document.createElement("div");
    this.readout.className = "tf-readout";
    this.picker = document.createElement("input");
    this.picker.type = "color";
    this.picker.className = "tf-picker";
    parent.append(this.canvas, this.readout, this.picker);
    this.ctx = this.canvas.getContext("2d");
    this.bind();
    new ResizeObserver(() => this.draw()).observe(this.canvas);
    this.draw();
  }
  hist;
  onChange;
  canvas;
  ctx;
  tf;
  logCounts;
  drag = null;
  wl = null;
  hover = null;
  picker;
  readout;
  get value() {
    return clone(this.tf);
  }
  set value(tf) {
    this.tf = clone(tf);
    this.draw();
  }
  // Geometry: CSS pixels within the canvas.
  width() {
    return this.canvas.clientWidth || 300;
  }
  x(v) {
    const { lo, hi } = this.hist;
    const t = (Math.min(hi, Math.max(lo, v)) - lo) / (hi - lo || 1);
    return PAD + t * (this.width() - 2 * PAD);
  }
  valueAt(x) {
    const { lo, hi } = this.hist;
    const t = (x - PAD) / Math.max(1, this.width() - 2 * PAD);
    return lo + Math.min(1, Math.max(0, t)) * (hi - lo);
  }
  y(alpha) {
    return PAD + (1 - Math.sqrt(Math.min(1, Math.max(0, alpha)))) * (CURVE_H - 2 * PAD);
  }
  alphaAt(y) {
    const t = 1 - (y - PAD) / (CURVE_H - 2 * PAD);
    const s = Math.min(1, Math.max(0, t));
    return s * s;
  }
  barTop() {
    return CURVE_H + GAP;
  }
  hit(x, y) {
    if (y >= this.barTop() - 2) {
      let best2 = -1;
      let bestD2 = HIT;
      this.tf.colors.forEach((c, i) => {
        const d = Math.abs(this.x(c[0]) - x);
        if (d <= bestD2) [best2, bestD2] = [i, d];
      });
      return best2 >= 0 ? { kind: "color", index: best2 } : null;
    }
    let best = -1;
    let bestD = HIT;
    this.tf.opacities.forEach((o, i) => {
      const d = Math.hypot(this.x(o[0]) - x, this.y(o[1]) - y);
      if (d <= bestD) [best, bestD] = [i, d];
    });
    return best >= 0 ? { kind: "opacity", index: best } : null;
  }
  bind() {
    const c = this.canvas;
    const pos = (e) => {
      const r = c.getBoundingClientRect();
      return [e.clientX - r.left, e.clientY - r.top];
    };
    c.addEventListener("contextmenu", (e) => {
      e.preventDefault();
      const [x, y] = pos(e);
      this.remove(this.hit(x, y));
    });
    c.addEventListener("dblclick", (e) => {
      const [x, y] = pos(e);
      const h = this.hit(x, y);
      if (h) this.remove(h);
    });
    c.addEventListener("pointerdown", (e) => {
      if (e.button === 2) return;
      const [x, y] = pos(e);
      c.setPointerCapture(e.pointerId);
      e.preventDefault();
      if (e.altKey || e.button === 1) {
        this.wl = { x0: x, y0: y, start: clone(this.tf) };
        return;
      }
      let hit = this.hit(x, y);
      if (!hit) hit = this.add(x, y);
      this.drag = { hit, moved: false, x0: x, y0: y, start: clone(this.tf) };
    });
    c.addEventListener("pointermove", (e) => {
      const [x, y] = pos(e);
      if (this.wl) {
        this.windowLevel(x - this.wl.x0, y - this.wl.y0);
        return;
      }
      if (!this.drag) {
        const h = this.hit(x, y);
        if (JSON.stringify(h) !== JSON.stringify(this.hover)) {
          this.hover = h;
          this.draw();
        }
        this.showReadout(h, x, y);
        return;
      }
      if (Math.hypot(x - this.drag.x0, y - this.drag.y0) > 2) this.drag.moved = true;
      if (this.drag.moved) this.move(this.drag.hit, x, y);
    });
    const end = (e) => {
      if (this.wl) {
        this.wl = null;
        this.onChange(this.value, false);
        return;
      }
      const d = this.drag;
      if (!d) return;
      this.drag = null;
      if (!d.moved && d.hit?.kind === "color" && JSON.stringify(d.start) === JSON.stringify(this.tf)) {
        this.pick(d.hit.index);
        return;
      }
      this.onChange(this.value, false);
      const [x, y] = pos(e);
      this.showReadout(this.hit(x, y), x, y);
    };
    c.addEventListener("pointerup", end);
    c.addEventListener("pointercancel", end);
    c.addEventListener("pointerleave", () => {
      if (!this.drag) this.readout.textContent = "";
    });
  }
  /** Adds a point or stop at (x, y); returns it. */
  add(x, y) {
    const v = this.valueAt(x);
    if (y >= this.barTop() - 2) {
      const rgb2 = colorAt(this.tf, v);
      const i2 = insertionIndex(this.tf.colors, v);
      this.tf.colors.splice(i2, 0, [v, ...rgb2]);
      this.changed(true);
      return { kind: "color", index: i2 };
    }
    const i = insertionIndex(this.tf.opacities, v);
    this.tf.opacities.splice(i, 0, [v, this.alphaAt(y)]);
    this.changed(true);
    return { kind: "opacity", index: i };
  }
  remove(h) {
    if (!h) return;
    const list = h.kind === "opacity" ? this.tf.opacities : this.tf.colors;
    if (list.length <= 1) return;
    list.splice(h.index, 1);
    this.hover = null;
    this.changed(false);
  }
  move(h, x, y) {
    if (!h) return;
    const list = h.kind === "opacity" ? this.tf.opacities : this.tf.colors;
    const lo = h.index > 0 ? list[h.index - 1][0] : -Infinity;
    const hi = h.index < list.length - 1 ? list[h.index + 1][0] : Infinity;
    list[h.index][0] = Math.min(hi, Math.max(lo, this.valueAt(x)));
    if (h.kind === "opacity") list[h.index][1] = this.alphaAt(y);
    this.changed(true);
    this.showReadout(h, x, y);
  }
  windowLevel(dx, dy) {
    const start = this.wl.start;
    const { lo, hi } = this.hist;
    const shift = dx / Math.max(1, this.width() - 2 * PAD) * (hi - lo);
    const spread = Math.exp(dy / 100);
    const visible = start.opacities.filter((o) => o[1] > 0);
    const pts = visible.length ? visible : start.opacities;
    const centre = (pts[0][0] + pts[pts.length - 1][0]) / 2;
    const map = (v) => centre + shift + (v - centre) * spread;
    this.tf = {
      ...clone(start),
      colors: start.colors.map((c) => [map(c[0]), c[1], c[2], c[3]]),
      opacities: start.opacities.map((o) => [map(o[0]), o[1]])
    };
    this.readout.textContent = `level ${fmt(centre + shift)} · window ×${spread.toFixed(2)}`;
    this.changed(true);
  }
  pick(index) {
    const c = this.tf.colors[index];
    this.picker.value = toHex([c[1], c[2], c[3]]);
    this.picker.oninput = () => {
      const rgb2 = fromHex(this.picker.value);
      this.tf.colors[index] = [this.tf.colors[index][0], ...rgb2];
      this.changed(true);
    };
    this.picker.onchange = () => this.onChange(this.value, false);
    this.picker.click();
  }
  changed(interactive) {
    this.draw();
    this.onChange(this.value, interactive);
  }
  showReadout(h, x, y) {
    if (h?.kind === "opacity") {
      const o = this.tf.opacities[h.index];
      this.readout.textContent = `${fmt(o[0])} · α ${o[1].toFixed(3)}`;
    } else if (h?.kind === "color") {
      this.readout.textContent = `${fmt(this.tf.colors[h.index][0])} · click for colour`;
    } else if (y < CURVE_H) {
      const bin = Math.floor((this.valueAt(x) - this.hist.lo) / (this.hist.hi - this.hist.lo || 1) * this.hist.counts.length);
      const n = this.hist.counts[Math.min(this.hist.counts.length - 1, Math.max(0, bin))];
      this.readout.textContent = `${fmt(this.valueAt(x))} · ${n.toLocaleString()} voxels`;
    } else {
      this.readout.textContent = `${fmt(this.valueAt(x))}`;
    }
  }
  draw() {
    const c = this.canvas;
    const dpr = window.devicePixelRatio || 1;
    const w = this.width();
    const h = this.barTop() + BAR_H + PAD;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr);
      c.height = Math.round(h * dpr);
      c.style.height = `${h}px`;
    }
    const g = this.ctx;
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    g.fillStyle = "#1b1e24";
    g.fillRect(0, 0, w, CURVE_H);
    g.fillStyle = "#3a4150";
    const n = this.logCounts.length;
    const bw = (w - 2 * PAD) / n;
    this.logCounts.forEach((t, i) => {
      const bh = t * (CURVE_H - 2 * PAD);
      g.fillRect(PAD + i * bw, CURVE_H - PAD - bh, Math.max(1, bw - 0.5), bh);
    });
    const grad = g.createLinearGradient(PAD, 0, w - PAD, 0);
    const { lo, hi } = this.hist;
    for (let i = 0; i <= 32; i++) {
      const v = lo + (hi - lo) * i / 32;
      const rgb2 = colorAt(this.tf, v);
      grad.addColorStop(i / 32, `rgba(${rgb2.map((x) => Math.round(x * 255)).join(",")},0.55)`);
    }
    const pts = this.tf.opacities;
    g.beginPath();
    g.moveTo(PAD, CURVE_H - PAD);
    g.lineTo(PAD, this.y(pts[0][1]));
    for (const [v, a] of pts) g.lineTo(this.x(v), this.y(a));
    g.lineTo(w - PAD, this.y(pts[pts.length - 1][1]));
    g.lineTo(w - PAD, CURVE_H - PAD);
    g.closePath();
    g.fillStyle = grad;
    g.fill();
    g.beginPath();
    g.moveTo(PAD, this.y(pts[0][1]));
    for (const [v, a] of pts) g.lineTo(this.x(v), this.y(a));
    g.lineTo(w - PAD, this.y(pts[pts.length - 1][1]));
    g.strokeStyle = "#e8e8e8";
    g.lineWidth = 1.5;
    g.stroke();
    pts.forEach(([v, a], i) => {
      const hov = this.hover?.kind === "opacity" && this.hover.index === i;
      g.beginPath();
      g.arc(this.x(v), this.y(a), hov ? 6 : 4.5, 0, 2 * Math.PI);
      g.fillStyle = hov ? "#ffd166" : "#f4f4f4";
      g.fill();
      g.strokeStyle = "#111";
      g.lineWidth = 1;
      g.stroke();
    });
    const top = this.barTop();
    const bar = g.createLinearGradient(PAD, 0, w - PAD, 0);
    for (let i = 0; i <= 64; i++) {
      const rgb2 = colorAt(this.tf, lo + (hi - lo) * i / 64);
      bar.addColorStop(i / 64, `rgb(${rgb2.map((x) => Math.round(x * 255)).join(",")})`);
    }
    g.fillStyle = bar;
    g.fillRect(PAD, top, w - 2 * PAD, BAR_H);
    this.tf.colors.forEach(([v, r, gg, b], i) => {
      const x = this.x(v);
      const hov = this.hover?.kind === "color" && this.hover.index === i;
      g.beginPath();
      g.moveTo(x, top + BAR_H - 7);
      g.lineTo(x - 5, top + BAR_H + 3);
      g.lineTo(x + 5, top + BAR_H + 3);
      g.closePath();
      g.fillStyle = toHex([r, gg, b]);
      g.fill();
      g.strokeStyle = hov ? "#ffd166" : "#f4f4f4";
      g.lineWidth = hov ? 2 : 1;
      g.stroke();
    });
  }
};
function clone(tf) {
  return {
    ...tf,
    colors: tf.colors.map((c) => [c[0], c[1], c[2], c[3]]),
    opacities: tf.opacities.map((o) => [o[0], o[1]]),
    ...tf.gradient_opacities && { gradient_opacities: tf.gradient_opacities.map((g) => [g[0], g[1]]) },
    ...tf.lighting && { lighting: { ...tf.lighting } }
  };
}
function insertionIndex(list, v) {
  const i = list.findIndex((p) => p[0] > v);
  return i < 0 ? list.length : i;
}
function colorAt(tf, v) {
  const c = tf.colors;
  if (v <= c[0][0]) return [c[0][1], c[0][2], c[0][3]];
  const last = c[c.length - 1];
  if (v >= last[0]) return [last[1], last[2], last[3]];
  const i = c.findIndex((p) => p[0] > v);
  const [v0, r0, g0, b0] = c[i - 1];
  const [v1, r1, g1, b1] = c[i];
  const t = v1 > v0 ? (v - v0) / (v1 - v0) : 1;
  return [r0 + (r1 - r0) * t, g0 + (g1 - g0) * t, b0 + (b1 - b0) * t];
}
function toHex(rgb2) {
  return "#" + rgb2.map((x) => Math.round(Math.min(1, Math.max(0, x)) * 255).toString(16).padStart(2, "0")).join("");
}
function fromHex(s) {
  const n = parseInt(s.slice(1), 16);
  return [(n >> 16 & 255) / 255, (n >> 8 & 255) / 255, (n & 255) / 255];
}
function fmt(v) {
  return Math.abs(v) >= 100 ? v.toFixed(0) : v.toFixed(1);
}
function windowRamp(window2, level) {
  const a = level - Math.max(1e-6, window2) / 2;
  const b = level + Math.max(1e-6, window2) / 2;
  return {
    colors: [
      [a, 0, 0, 0],
      [b, 1, 1, 1]
    ],
    opacities: [
      [a, 0],
      [b, 1]
    ],
    unit_distance: 1
  };
}

// src/transfer-editor/panel.ts
var GROUPS = [
  ["brickcast", "brickcast"],
  ["slicer", "3D Slicer"]
];
var TransferPanel = class {
  constructor(info, presets, on) {
    this.info = info;
    this.presets = presets;
    this.on = on;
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
      el("p", { class: "hint", text: "drag points · click to add · right-click to remove · alt-drag: window/level" })
    ];
  }
  info;
  presets;
  on;
  /** The section's contents, in order. */
  elements;
  name;
  current;
  presetSelect;
  customOption;
  editor;
  /** The current transfer function. */
  get tf() {
    return this.current;
  }
  /** The current preset's name, "custom" once edited, or the loaded file's name. */
  get label() {
    return this.name === "custom" ? this.customOption.text : this.name;
  }
  /** Applies a function read from a file (`label`: the file or the volume property it came from). */
  load(tf, label) {
    this.current = tf;
    this.editor.value = tf;
    this.markCustom(label);
    this.on.material(tf);
    this.on.change(tf, false);
  }
  /** The preset list: one group per origin, and "custom". */
  presetList() {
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
  describe() {
    const p = this.presets.find((q) => q.name === this.name);
    this.presetSelect.title = p ? `${p.name}: ${p.description}` : "transfer-function preset (edited or loaded)";
  }
  /**
   * The blend mode went from `from` to `to`: a preset follows the new mode's
   * default when that differs from the old mode's (composite ↔ projections).
   * Returns whether the function changed (the caller sends it).
   */
  followBlend(from, to) {
    const d = this.info.default_presets;
    return this.name !== "custom" && d[from] !== d[to] && this.choose(d[to]);
  }
  /** Switches to preset `name`, if it exists. */
  choose(name) {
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
  markCustom(label) {
    if (label !== void 0) this.customOption.text = label;
    else if (this.name !== "custom") this.customOption.text = "custom";
    this.name = "custom";
    this.presetSelect.value = "custom";
    this.describe();
  }
  /** W / L inputs over the value range and the button that applies them as a grey ramp. */
  windowLevel() {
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
};

// src/viewer/canvas.ts
var WHEEL_END_MS = 160;
var ImageCanvas = class {
  constructor(parent, camera, onCamera, onResize) {
    this.camera = camera;
    this.onCamera = onCamera;
    this.onResize = onResize;
    this.canvas = document.createElement("canvas");
    this.canvas.className = "view-canvas";
    this.canvas.tabIndex = 0;
    this.canvas.setAttribute("aria-label", "volume rendering: drag to rotate, shift-drag to pan, wheel to zoom");
    parent.append(this.canvas);
    this.ctx = this.canvas.getContext("2d");
    this.bind();
    new ResizeObserver(() => this.resize()).observe(parent);
  }
  camera;
  onCamera;
  onResize;
  canvas;
  ctx;
  lastFrame = 0;
  bitmap = null;
  pointers = /* @__PURE__ */ new Map();
  mode = null;
  wheelTimer = 0;
  size() {
    return [this.canvas.width, this.canvas.height];
  }
  resize() {
    const p = this.canvas.parentElement;
    const w = Math.max(16, Math.min(4096, Math.floor(p.clientWidth)));
    const h = Math.max(16, Math.min(4096, Math.floor(p.clientHeight)));
    if (w === this.canvas.width && h === this.canvas.height) return;
    this.canvas.width = w;
    this.canvas.height = h;
    this.paint();
    this.onResize(w, h);
  }
  /** Paints a frame unless a newer one was painted already (decoding is asynchronous). */
  async show(header, image) {
    const bitmap = await createImageBitmap(image);
    if (header.frame < this.lastFrame) {
      bitmap.close();
      return false;
    }
    this.lastFrame = header.frame;
    this.bitmap?.close();
    this.bitmap = bitmap;
    this.paint();
    return true;
  }
  paint() {
    const g = this.ctx;
    g.fillStyle = "#000";
    g.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!this.bitmap) return;
    g.imageSmoothingEnabled = true;
    g.imageSmoothingQuality = "high";
    g.drawImage(this.bitmap, 0, 0, this.canvas.width, this.canvas.height);
  }
  bind() {
    const c = this.canvas;
    c.addEventListener("contextmenu", (e) => e.preventDefault());
    c.addEventListener("pointerdown", (e) => {
      c.setPointerCapture(e.pointerId);
      c.focus();
      this.pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
      this.mode = e.button === 2 || e.shiftKey || e.ctrlKey || this.pointers.size > 1 ? "pan" : "rotate";
      e.preventDefault();
    });
    c.addEventListener("pointermove", (e) => {
      const p = this.pointers.get(e.pointerId);
      if (!p || !this.mode) return;
      const [w, h] = this.size();
      if (this.pointers.size === 2) {
        const [a, b] = [...this.pointers.values()];
        const before = Math.hypot(a.x - b.x, a.y - b.y);
        const mid0 = [(a.x + b.x) / 2, (a.y + b.y) / 2];
        p.x = e.clientX;
        p.y = e.clientY;
        const after = Math.hypot(a.x - b.x, a.y - b.y);
        const mid1 = [(a.x + b.x) / 2, (a.y + b.y) / 2];
        if (before > 0) {
          const r = c.getBoundingClientRect();
          this.camera.zoomAt(after / before, mid1[0] - r.left, mid1[1] - r.top, w, h);
        }
        this.camera.panBy(mid1[0] - mid0[0], mid1[1] - mid0[1], h);
        this.onCamera(true);
        return;
      }
      const dx = e.clientX - p.x;
      const dy = e.clientY - p.y;
      p.x = e.clientX;
      p.y = e.clientY;
      if (dx === 0 && dy === 0) return;
      if (this.mode === "pan") this.camera.panBy(dx, dy, h);
      else this.camera.rotate(dx, dy, h);
      this.onCamera(true);
    });
    const end = (e) => {
      if (!this.pointers.delete(e.pointerId)) return;
      if (this.pointers.size === 0) {
        this.mode = null;
        this.onCamera(false);
      }
    };
    c.addEventListener("pointerup", end);
    c.addEventListener("pointercancel", end);
    c.addEventListener(
      "wheel",
      (e) => {
        e.preventDefault();
        const r = c.getBoundingClientRect();
        const [w, h] = this.size();
        const unit = e.deltaMode === 1 ? 33 : e.deltaMode === 2 ? 400 : 1;
        this.camera.zoomAt(Math.exp(-e.deltaY * unit / 1e3), e.clientX - r.left, e.clientY - r.top, w, h);
        this.onCamera(true);
        clearTimeout(this.wheelTimer);
        this.wheelTimer = window.setTimeout(() => this.onCamera(false), WHEEL_END_MS);
      },
      { passive: false }
    );
  }
};

// src/viewer/clipping.ts
var AXES = [
  { name: "x", lo: "R", hi: "L" },
  { name: "y", lo: "A", hi: "P" },
  { name: "z", lo: "I", hi: "S" }
];
var STEPS = 1e3;
var ClippingControls = class {
  constructor(bounds, viewDirection, onChange) {
    this.bounds = bounds;
    this.viewDirection = viewDirection;
    this.onChange = onChange;
    const rows = [];
    AXES.forEach((a, axis) => {
      const pair = [0, 1].map((side) => {
        const s = el("input", {
          type: "range",
          min: 0,
          max: STEPS,
          value: side * STEPS,
          id: `crop-${a.name}${side ? "1" : "0"}`,
          title: `crop ${a.name} ${side ? "high (" + a.hi + ")" : "low (" + a.lo + ")"}`
        });
        s.addEventListener("input", () => this.slide(axis, side, true));
        s.addEventListener("change", () => this.slide(axis, side, false));
        return s;
      });
      this.sliders.push(pair);
      rows.push(
        el("div", { class: "crop-row" }, el("span", { class: "row-label", text: `${a.lo}–${a.hi}` }), el("div", { class: "crop-pair" }, ...pair))
      );
    });
    this.planeBox = checkbox("clip-plane", false, (v) => {
      this.planeOn = v;
      if (v) this.normal = this.viewDirection();
      this.emit(false);
    });
    this.offsetSlider = el("input", { type: "range", min: -STEPS, max: STEPS, value: 0, id: "clip-offset", title: "clip plane offset" });
    this.offsetSlider.addEventListener("input", () => {
      this.offset = Number(this.offsetSlider.value) / STEPS;
      if (this.planeOn) this.emit(true);
    });
    this.offsetSlider.addEventListener("change", () => this.planeOn && this.emit(false));
    this.element = el(
      "div",
      {},
      ...rows,
      el("div", { class: "row" }, el("label", { class: "row-label", for: "clip-plane", text: "Clip plane" }), this.planeBox, this.offsetSlider),
      el(
        "div",
        { class: "buttons" },
        button("Align to view", "clip plane normal along the viewing direction", () => {
          this.normal = this.viewDirection();
          this.setPlane(true);
        }),
        button("Flip", "keep the other side", () => {
          this.normal = [-this.normal[0], -this.normal[1], -this.normal[2]];
          this.offset = -this.offset;
          this.offsetSlider.value = String(Math.round(this.offset * STEPS));
          this.setPlane(true);
        }),
        button("Reset", "no crop, no clip plane", () => this.reset(), { id: "clip-reset" })
      )
    );
  }
  bounds;
  viewDirection;
  onChange;
  element;
  /** Crop fractions: [axis][0 = low, 1 = high]. */
  crop = [
    [0, 1],
    [0, 1],
    [0, 1]
  ];
  sliders = [];
  planeOn = false;
  normal = [0, 1, 0];
  offset = 0;
  offsetSlider;
  planeBox;
  slide(axis, side, interactive) {
    const [lo, hi] = this.sliders[axis];
    let a = Number(lo.value);
    let b = Number(hi.value);
    if (b - a < STEPS / 100) {
      if (side === 0) a = b - STEPS / 100;
      else b = a + STEPS / 100;
      lo.value = String(a);
      hi.value = String(b);
    }
    this.crop[axis] = [Number(lo.value) / STEPS, Number(hi.value) / STEPS];
    this.emit(interactive);
  }
  setPlane(on) {
    this.planeOn = on;
    this.planeBox.checked = on;
    this.emit(false);
  }
  togglePlane() {
    if (!this.planeOn) this.normal = this.viewDirection();
    this.setPlane(!this.planeOn);
  }
  reset() {
    this.crop = [
      [0, 1],
      [0, 1],
      [0, 1]
    ];
    this.sliders.forEach(([lo, hi]) => {
      lo.value = "0";
      hi.value = String(STEPS);
    });
    this.offset = 0;
    this.offsetSlider.value = "0";
    this.setPlane(false);
  }
  value() {
    const [lo, hi] = this.bounds;
    const full = this.crop.every(([a, b]) => a <= 0 && b >= 1);
    const at = (axis, f) => lo[axis] + f * (hi[axis] - lo[axis]);
    const crop = full ? null : [
      [0, 1, 2].map((a) => at(a, this.crop[a][0]) - (this.crop[a][0] <= 0 ? 0.5 : 0)),
      [0, 1, 2].map((a) => at(a, this.crop[a][1]) + (this.crop[a][1] >= 1 ? 0.5 : 0))
    ];
    let plane = null;
    if (this.planeOn) {
      const radius = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2;
      const d = this.offset * radius;
      const p = [0, 1, 2].map((a) => (lo[a] + hi[a]) / 2 + d * this.normal[a]);
      plane = [p, this.normal];
    }
    return { crop, plane };
  }
  emit(interactive) {
    this.onChange(this.value(), interactive);
  }
};

// src/viewer/keyboard.ts
var VIEWS = { a: "A", p: "P", l: "L", r: "R", s: "S", i: "I" };
var STEP_DEG = 10;
var ZOOM_STEP = 1.2;
function plainKeys(act) {
  const keys = {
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
    "?": act.toggleHelp
  };
  for (const [k, v] of Object.entries(VIEWS)) keys[k] = () => act.view(v);
  return keys;
}
function bindKeys(act) {
  const keys = plainKeys(act);
  document.addEventListener("keydown", (e) => {
    const t = e.target;
    if (t.closest("input, select, textarea")) return;
    if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === "s") {
      e.preventDefault();
      act.save();
      return;
    }
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    const run = Object.hasOwn(keys, e.key) ? keys[e.key] : void 0;
    if (!run) return;
    run();
    e.preventDefault();
  });
}
function helpPanel() {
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
    ["?", "this help"]
  ];
  return el(
    "div",
    { class: "help hidden", id: "help" },
    el("h2", { text: "Keyboard" }),
    el("dl", {}, ...rows.flatMap(([k, v]) => [el("dt", { text: k }), el("dd", { text: v })]))
  );
}

// src/viewer/labels.ts
var PICK_AFTER_MS = 60;
var MODES = [
  ["fused", "inside the volume"],
  ["alone", "labels alone"],
  ["colorize", "colorize the volume"]
];
function hex(c) {
  return "#" + c.map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255).toString(16).padStart(2, "0")).join("");
}
function rgb(h) {
  return [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);
}
var LabelPanel = class {
  constructor(labels, on) {
    this.on = on;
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
        text: `${labels.labels.length} labels in ${labels.name} · drawn in the composite mode · hover the image to name one`
      })
    ];
  }
  on;
  /** The section's contents, in order. */
  elements;
  /** The hover readout, laid over the image. */
  readout;
  mode;
  solo = 0;
  /** Every label's current state, by value. */
  state = /* @__PURE__ */ new Map();
  /** Labels the user changed: sent in full with every update (so a merge or a reconnect loses none). */
  touched = /* @__PURE__ */ new Set();
  rows = /* @__PURE__ */ new Map();
  pickTimer = 0;
  /** Where the readout is (CSS pixels in the image) and the frame pixel it names. */
  pickedAt = null;
  pickedPixel = null;
  /** The `labels` section of an update: mode, solo and the labels changed so far. */
  json() {
    const edits = [...this.touched].map((v) => ({ ...this.state.get(v) }));
    return { mode: this.mode, solo: this.solo, edits };
  }
  /** Hovering `canvas` asks, after a pause, which label is under the pointer. */
  watch(canvas) {
    canvas.addEventListener("pointermove", (e) => {
      clearTimeout(this.pickTimer);
      if (e.buttons !== 0) return;
      const r = canvas.getBoundingClientRect();
      const x = Math.floor((e.clientX - r.left) * canvas.width / r.width);
      const y = Math.floor((e.clientY - r.top) * canvas.height / r.height);
      if (x < 0 || y < 0 || x >= canvas.width || y >= canvas.height) return;
      this.pickTimer = window.setTimeout(() => {
        this.pickedAt = [e.clientX - r.left, e.clientY - r.top];
        this.pickedPixel = [x, y];
        this.on.pick(x, y);
      }, PICK_AFTER_MS);
    });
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
  picked(reply) {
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
  item(l) {
    const s = this.state.get(l.value);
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
      opacity
    );
    this.rows.set(v, { item, name: l.name.toLowerCase(), soloButton });
    return item;
  }
  edit(v, change, interactive) {
    Object.assign(this.state.get(v), change);
    this.touched.add(v);
    this.send(interactive);
  }
  toggleSolo(v) {
    this.solo = this.solo === v ? 0 : v;
    for (const [value, r] of this.rows) r.soloButton.classList.toggle("active", value === this.solo);
    this.send(false);
  }
  filter(text) {
    const q = text.trim().toLowerCase();
    for (const r of this.rows.values()) r.item.classList.toggle("hidden", q !== "" && !r.name.includes(q));
  }
  send(interactive) {
    this.on.change(this.json(), interactive);
    if (!interactive && this.pickedPixel) this.on.pick(...this.pickedPixel);
  }
};
function labelPanel(info, on) {
  return info.labels ? new LabelPanel(info.labels, on) : null;
}

// src/viewer/lighting.ts
var FIELDS = [
  // key, label, min, VTK's max, step
  ["ambient", "Ambient", 0, 1, 0.01],
  ["diffuse", "Diffuse", 0, 1, 0.01],
  ["specular", "Specular", 0, 1, 0.01],
  ["specular_power", "Spec. power", 1, 128, 1]
];
var LightingControls = class {
  constructor(initial, max, onChange) {
    this.onChange = onChange;
    this.current = { ...initial };
    this.rows = FIELDS.map(([key, label, min, vtkMax, step]) => {
      const hi = Math.min(vtkMax, key === "specular_power" ? max[1] : max[0]);
      const range = el("input", { type: "range", id: `light-${key.replace("_", "-")}`, min, max: hi, step, title: `${label.toLowerCase()} (${min}–${hi})` });
      const readout = el("span", { class: "readout" });
      this.inputs.set(key, { range, readout });
      const changed = (interactive) => {
        this.current = { ...this.current, [key]: Number(range.value) };
        readout.textContent = fmt2(key, this.current[key]);
        this.onChange(this.current, interactive);
      };
      range.addEventListener("input", () => changed(true));
      range.addEventListener("change", () => changed(false));
      return row(label, range, readout);
    });
    this.show();
  }
  onChange;
  /** One row per coefficient. */
  rows;
  inputs = /* @__PURE__ */ new Map();
  current;
  get value() {
    return this.current;
  }
  /** Sets the sliders (without reporting a change). */
  set value(l) {
    this.current = { ...l };
    this.show();
  }
  show() {
    for (const [key, { range, readout }] of this.inputs) {
      range.value = String(this.current[key]);
      readout.textContent = fmt2(key, this.current[key]);
    }
  }
};
function fmt2(key, v) {
  return key === "specular_power" ? v.toFixed(0) : v.toFixed(2);
}

// src/viewer/rendering.ts
var QUALITY = { fast: 2, normal: 1, fine: 0.5 };
var BLENDS = ["composite", "mip", "minip", "average"];
var QUALITIES = ["fast", "normal", "fine"];
var RenderingControls = class {
  constructor(camera, info, background, on) {
    this.camera = camera;
    this.info = info;
    this.on = on;
    this.render = {
      blend: "composite",
      shading: true,
      interpolation: "linear",
      sample_distance: null,
      background,
      lighting: { ...info.default_lighting }
    };
    this.lighting = new LightingControls(this.render.lighting, info.max_lighting, (l, interactive) => {
      this.render.lighting = { ...l };
      this.on.lighting(interactive);
    });
    const blends = [
      ["composite", "composite"],
      ["mip", "MIP"],
      ["minip", "MinIP"],
      ["average", "average"]
    ];
    this.blendSelect = select("blend", blends, this.render.blend, (b) => this.setBlend(b));
    this.shadingBox = checkbox("shading", this.render.shading, (v) => this.setShading(v));
    const projections = [
      ["orthographic", "orthographic"],
      ["perspective", "perspective"]
    ];
    this.projectionSelect = select("projection", projections, camera.projection, (p) => this.setProjection(p));
    const qualities = [
      ["fast", "fast (1 sample / voxel)"],
      ["normal", "normal (2 / voxel)"],
      ["fine", "fine (4 / voxel)"]
    ];
    this.qualitySelect = select("quality", qualities, this.quality, (q) => this.setQuality(q));
    const interpolations = [
      ["linear", "trilinear"],
      ["nearest", "nearest (true voxels)"]
    ];
    this.interpolationSelect = select(
      "interpolation",
      interpolations,
      this.render.interpolation,
      (i) => this.setInterpolation(i)
    );
  }
  camera;
  info;
  on;
  render;
  blendSelect;
  shadingBox;
  projectionSelect;
  qualitySelect;
  interpolationSelect;
  lighting;
  quality = "normal";
  setInterpolation(i) {
    this.render.interpolation = i;
    this.interpolationSelect.value = i;
    this.on.render();
  }
  setBlend(b) {
    const from = this.render.blend;
    this.render.blend = b;
    this.blendSelect.value = b;
    this.on.blend(from);
  }
  nextBlend() {
    this.setBlend(BLENDS[(BLENDS.indexOf(this.render.blend) + 1) % BLENDS.length]);
  }
  setShading(on) {
    this.render.shading = on;
    this.shadingBox.checked = on;
    this.on.render();
  }
  /**
   * Takes the shading and lighting `tf` asks for (core's defaults where it
   * says nothing), without sending them: the caller sends them with `tf`.
   */
  applyMaterial(tf) {
    this.render.shading = tf.shading ?? true;
    this.shadingBox.checked = this.render.shading;
    this.render.lighting = { ...tf.lighting ?? this.info.default_lighting };
    this.lighting.value = this.render.lighting;
  }
  setProjection(p) {
    this.camera.projection = p;
    this.projectionSelect.value = p;
    this.on.view();
  }
  toggleProjection() {
    this.setProjection(this.camera.projection === "orthographic" ? "perspective" : "orthographic");
  }
  setQuality(q) {
    this.quality = q;
    this.qualitySelect.value = q;
    this.render.sample_distance = q === "normal" ? null : this.info.default_sample_distance * QUALITY[q];
    this.on.render();
  }
  nextQuality() {
    this.setQuality(QUALITIES[(QUALITIES.indexOf(this.quality) + 1) % QUALITIES.length]);
  }
};

// src/viewer/status.ts
var KEEP_FRAMES = 1e3;
var TOAST_MS = 5e3;
var StatusView = class {
  debug = { frames: [], drawn: 0, firstFrameMs: null, errors: [], status: "connecting" };
  toast = el("div", { class: "toast", role: "status" });
  dot = el("span", { class: "status connecting", title: "connection" });
  frameInfo = el("dl", { class: "frame-info" });
  toastTimer = 0;
  constructor() {
    window.brickcast = this.debug;
  }
  error(m) {
    this.debug.errors.push(m);
    this.toast.textContent = m;
    this.toast.classList.add("visible");
    clearTimeout(this.toastTimer);
    this.toastTimer = window.setTimeout(() => this.toast.classList.remove("visible"), TOAST_MS);
  }
  status(s) {
    this.debug.status = s;
    this.dot.className = `status ${s}`;
    this.dot.title = `connection: ${s}`;
  }
  /** A frame arrived (it may be dropped as stale before it is drawn). */
  received(h) {
    this.debug.frames.push({ ...h, t: performance.now() });
    if (this.debug.frames.length > KEEP_FRAMES) this.debug.frames.shift();
  }
  /** A frame is on the canvas. */
  drawn(h) {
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
      el("dd", { text: `${h.sample_distance.toFixed(3)} mm` })
    );
  }
};
function volumeInfo(info) {
  const fmt3 = (v, d = 2) => v.map((x) => +x.toFixed(d)).join(" × ");
  const [vlo, vhi] = info.value_range;
  return el(
    "dl",
    { class: "volume-info" },
    el("dt", { text: "source" }),
    el("dd", { text: `${info.name}${info.modality ? " · " + info.modality : ""}` }),
    el("dt", { text: "dims" }),
    el("dd", { id: "info-dims", text: info.dims.join(" × ") }),
    el("dt", { text: "spacing" }),
    el("dd", { text: `${fmt3(info.spacing, 3)} mm` }),
    el("dt", { text: "values" }),
    el("dd", { text: `${vlo.toFixed(0)} … ${vhi.toFixed(0)}${info.modality === "CT" ? " HU" : ""}` })
  );
}

// src/viewer/still.ts
var StillControls = class {
  constructor(info, size, still) {
    this.info = info;
    this.size = size;
    this.still = still;
    const scales = [
      ["1", "1×"],
      ["2", "2×"]
    ];
    this.scale = select("still-scale", scales, "1", () => {
    });
    this.saveButton = button("Save PNG", "render a full-quality still and download it (Ctrl+S)", () => void this.save());
    this.saveButton.id = "save-png";
  }
  info;
  size;
  still;
  saveButton;
  scale;
  async save() {
    const k = Number(this.scale.value);
    const [w, h] = this.size();
    const size = [Math.min(this.info.max_edge, w * k), Math.min(this.info.max_edge, h * k)];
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
};

// src/viewer/warnings.ts
var PREFIX = /^warning:\s*/i;
function warningBanner(warnings) {
  if (warnings.length === 0) return null;
  const title = warnings.length === 1 ? "Warning: this volume may be incomplete" : `${warnings.length} warnings: this volume may be incomplete`;
  const banner = el(
    "div",
    { class: "warnings", id: "warnings", role: "alert" },
    el("div", { class: "warnings-text" }, el("strong", { text: title }), el("ul", {}, ...warnings.map((w) => el("li", { text: w.replace(PREFIX, "") }))))
  );
  banner.append(button("×", "hide these warnings", () => banner.remove(), { class: "warnings-close" }));
  return banner;
}

// src/main.ts
var BACKGROUND = [0.043, 0.047, 0.059];
function buildControls(info, presets, viewport, status, conn) {
  const camera = new Trackball();
  const sendView = (interactive) => conn().update({ view: camera.json() }, interactive);
  const canvas = new ImageCanvas(viewport, camera, sendView, (w, h) => conn()?.update({ size: [w, h] }, false));
  const render = () => ({ ...rendering.render });
  const rendering = new RenderingControls(camera, info, BACKGROUND, {
    render: () => conn().update({ render: render() }, false),
    lighting: (interactive) => conn().update({ render: render() }, interactive),
    view: () => sendView(false),
    // Projections and composite start from different presets: the new mode's goes out with it.
    blend: (from) => {
      const followed = transfer.followBlend(from, rendering.render.blend);
      conn().update(followed ? { tf: transfer.tf, render: render() } : { render: render() }, false);
    }
  });
  const transfer = new TransferPanel(info, presets, {
    change: (tf, interactive) => conn().update({ tf, render: render() }, interactive),
    material: (tf) => rendering.applyMaterial(tf)
  });
  const files = new TransferFiles(info, {
    current: () => ({ tf: { ...transfer.tf, shading: rendering.render.shading, lighting: { ...rendering.render.lighting } }, name: transfer.label }),
    loaded: (tf, label) => transfer.load(tf, label),
    error: (m) => status.error(m)
  });
  rendering.applyMaterial(transfer.tf);
  const clipping = new ClippingControls(info.world_bounds, () => camera.direction(), (c, interactive) => conn().update({ clipping: c }, interactive));
  const still = new StillControls(info, () => canvas.size(), (size) => conn().still(size));
  const labels = labelPanel(info, {
    change: (l, interactive) => conn().update({ labels: l }, interactive),
    pick: (x, y) => conn().pick(x, y)
  });
  if (labels) {
    labels.watch(canvas.canvas);
    viewport.append(labels.readout);
  }
  return { camera, canvas, transfer, files, rendering, clipping, still, labels };
}
function fillPanel(panel, c, info, status, toggleHelp, act) {
  const views = Object.keys(STANDARD_VIEWS).map(
    (v) => button(v, `${STANDARD_VIEWS[v].label} view (${v.toLowerCase()})`, () => act.view(v), { id: `view-${v}` })
  );
  const r = c.rendering;
  panel.append(
    el("header", { class: "panel-header" }, el("h1", { text: "brickcast" }), status.dot, button("?", "keyboard shortcuts (?)", toggleHelp)),
    section("View", el("div", { class: "buttons views" }, ...views, button("Reset", "reset the camera (0)", act.reset, { id: "reset" })), row("Projection", r.projectionSelect)),
    section("Transfer function", ...c.transfer.elements, ...c.files.elements),
    ...c.labels ? [Object.assign(section("Labels", ...c.labels.elements), { id: "label-panel" })] : [],
    section(
      "Rendering",
      row("Mode", r.blendSelect),
      row("Shading", r.shadingBox),
      ...r.lighting.rows,
      row("Quality", r.qualitySelect),
      row("Voxels", r.interpolationSelect),
      el("div", { class: "buttons" }, c.still.saveButton, c.still.scale)
    ),
    section("Crop & clip", c.clipping.element),
    section("Info", volumeInfo(info), status.frameInfo)
  );
}
function actions(c, sendView, toggleHelp) {
  const { camera, canvas, rendering } = c;
  const px = (deg) => canvas.size()[1] * deg / 180;
  const move = (f) => {
    f();
    sendView();
  };
  return {
    view: (v) => move(() => camera.standard(v)),
    reset: () => move(() => camera.reset()),
    rotate: (dx, dy) => move(() => camera.rotate(px(dx), px(dy), canvas.size()[1])),
    roll: (deg) => move(() => camera.roll(deg * Math.PI / 180)),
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
    save: () => void c.still.save()
  };
}
async function main() {
  const status = new StatusView();
  const [info, presets] = await Promise.all([fetchJson("/api/info"), fetchJson("/api/presets")]);
  const viewport = el("div", { class: "viewport", id: "viewport" });
  const help = helpPanel();
  const stage = el("div", { class: "stage" }, warningBanner(info.warnings), viewport, status.toast, help);
  const panel = el("aside", { class: "panel" });
  document.body.append(el("main", { class: "app" }, stage, panel));
  let conn;
  const c = buildControls(info, presets, viewport, status, () => conn);
  const toggleHelp = () => help.classList.toggle("hidden");
  const act = actions(c, () => conn.update({ view: c.camera.json() }, false), toggleHelp);
  fillPanel(panel, c, info, status, toggleHelp, act);
  const sections = () => ({
    size: c.canvas.size(),
    view: c.camera.json(),
    tf: c.transfer.tf,
    render: c.rendering.render,
    clipping: c.clipping.value(),
    jpeg_quality: info.jpeg_quality,
    ...c.labels ? { labels: c.labels.json() } : {}
  });
  status.debug.state = sections;
  conn = new Connection(`ws://${location.host}/ws`, sections, {
    frame: (h, image) => {
      status.received(h);
      void c.canvas.show(h, image).then((drawn) => drawn && status.drawn(h));
    },
    error: (m) => status.error(m),
    status: (s) => status.status(s),
    pick: (r) => c.labels?.picked(r)
  });
  bindKeys(act);
}
main().catch((e) => {
  document.body.append(el("pre", { class: "fatal", text: `brickcast view failed to start: ${String(e)}` }));
  throw e;
});
