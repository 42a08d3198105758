// End-to-end test of `brickcast view` in headless Chromium (Debian's
// /usr/bin/chromium, driven by playwright-core): the page loads, the first
// frame arrives and is not blank, dragging rotates, presets and an opacity
// point change the image, crop and keyboard work, "Save PNG" downloads a PNG,
// and the console stays clean. Then a DICOM series with an unreadable file
// (written by e2e/dicom.mjs) shows the load's warning in a banner, and the
// intact series none. And with `--token` the page is refused without it,
// served (frames over the WebSocket) after `?token=`, and the cookie carries
// it on a reload. With --labels (a CT and a .seg.nrrd written by the test) the
// label panel lists the labels, hiding one changes the frame and hovering
// names the label under the cursor. Screenshots and the measured figures go to
// e2e/screenshots/ (git-ignored).
//
//   npm run e2e                     # needs a built brickcast (cargo build --release -p brickcast-cli)
//   BRICKCAST_BIN=path/to/brickcast BRICKCAST_E2E_PHANTOM=512 npm run e2e
//
// The browser window is sized so that the image canvas is 512×512.

import { test } from "node:test";
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import { randomBytes } from "node:crypto";
import { existsSync, mkdirSync, mkdtempSync, rmSync, writeFileSync, readFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";
import { corrupt, writeSeries } from "./dicom.mjs";

const here = dirname(fileURLToPath(import.meta.url));
const repo = resolve(here, "../..");
const shots = join(here, "screenshots");
mkdirSync(shots, { recursive: true });

const CANVAS = 512;
const PANEL = 320; // web/style.css .panel width
const PHANTOM = Number(process.env.BRICKCAST_E2E_PHANTOM ?? 256);

function findBinary() {
  const candidates = [
    process.env.BRICKCAST_BIN,
    process.env.CARGO_TARGET_DIR && join(process.env.CARGO_TARGET_DIR, "release/brickcast"),
    join(repo, "target/release/brickcast"),
  ].filter(Boolean);
  const found = candidates.find((p) => existsSync(p));
  assert.ok(found, `no brickcast binary (tried ${candidates.join(", ")}); run cargo build --release -p brickcast-cli`);
  return found;
}

/** Starts `brickcast view ARGS` on a free port (the phantom unless ARGS name
 * an input); resolves with the URL it prints and the process. */
function startServer(args = ["--phantom-size", `${PHANTOM},${PHANTOM},${PHANTOM}`]) {
  const bin = findBinary();
  const proc = spawn(bin, ["view", "--no-browser", "--port", "0", ...args], { stdio: ["ignore", "pipe", "pipe"] });
  let err = "";
  proc.stderr.on("data", (d) => (err += d));
  return new Promise((resolve, reject) => {
    let out = "";
    const timer = setTimeout(() => reject(new Error(`no URL from brickcast view within 120 s; stderr: ${err}`)), 120_000);
    proc.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/http:\/\/\S+\/(\?token=\S+)?/);
      if (m) {
        clearTimeout(timer);
        resolve({ url: m[0], proc });
      }
    });
    proc.on("exit", (code) => reject(new Error(`brickcast view exited with ${code}: ${err}`)));
  });
}

/** Headless Chromium (Debian's, or $CHROMIUM). */
function launchBrowser() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    args: [
      "--headless",
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
    ],
  });
}

/** Waits until `page` has drawn a frame that came over its WebSocket. */
async function firstFrame(page) {
  await page.waitForFunction(() => window.brickcast && window.brickcast.drawn > 0, null, { timeout: 60_000 });
}

/** A 64×64 grey thumbnail of the image canvas, and the fraction of pixels that are not background. */
async function snapshot(page) {
  return page.evaluate(() => {
    const c = document.querySelector(".view-canvas");
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    const n = 64;
    const thumb = new Array(n * n).fill(0);
    let lit = 0;
    for (let y = 0; y < c.height; y++) {
      for (let x = 0; x < c.width; x++) {
        const i = 4 * (y * c.width + x);
        const g = (d[i] + d[i + 1] + d[i + 2]) / 3;
        if (g > 30) lit++;
        thumb[Math.floor((y * n) / c.height) * n + Math.floor((x * n) / c.width)] += g;
      }
    }
    const per = (c.width * c.height) / (n * n);
    return { thumb: thumb.map((v) => v / per), lit: lit / (c.width * c.height) };
  });
}

function difference(a, b) {
  let s = 0;
  for (let i = 0; i < a.thumb.length; i++) s += Math.abs(a.thumb[i] - b.thumb[i]);
  return s / a.thumb.length;
}

/** Waits for a full-quality frame that arrived after page time `since`; returns its header. */
async function fullFrameAfter(page, since) {
  await page.waitForFunction(
    (t) => window.brickcast.frames.some((f) => f.t > t && !f.interactive && f.type === "frame"),
    since,
    { timeout: 60_000, polling: 20 },
  );
  // Let the bitmap decode and paint.
  await page.waitForTimeout(100);
  return page.evaluate((t) => window.brickcast.frames.find((f) => f.t > t && !f.interactive), since);
}

const now = (page) => page.evaluate(() => performance.now());

test("brickcast view in headless Chromium", { timeout: 600_000 }, async (t) => {
  const { url, proc } = await startServer();
  const browser = await launchBrowser();
  const metrics = { phantom: PHANTOM, canvas: CANVAS };
  const consoleErrors = [];
  try {
    const context = await browser.newContext({ viewport: { width: CANVAS + PANEL, height: CANVAS }, acceptDownloads: true });
    const page = await context.newPage();
    page.on("console", (m) => m.type() === "error" && consoleErrors.push(m.text()));
    page.on("pageerror", (e) => consoleErrors.push(String(e)));

    await t.test("the page loads and the first frame is not blank", async () => {
      await page.goto(url);
      await firstFrame(page);
      metrics.first_frame_ms = Math.round(await page.evaluate(() => window.brickcast.firstFrameMs));
      const size = await page.evaluate(() => [document.querySelector(".view-canvas").width, document.querySelector(".view-canvas").height]);
      assert.deepEqual(size, [CANVAS, CANVAS]);
      const s = await snapshot(page);
      assert.ok(s.lit > 0.05, `only ${(100 * s.lit).toFixed(1)} % of the first frame is lit`);
      assert.match(await page.textContent("#info-dims"), new RegExp(`${PHANTOM} × ${PHANTOM} × ${PHANTOM}`));
      // The phantom loads without warnings: no banner.
      assert.equal(await page.locator("#warnings").count(), 0);
      await page.screenshot({ path: join(shots, "1-first-frame.png") });
    });

    await t.test("dragging rotates the volume; cut frames while dragging, full quality after", async () => {
      const before = await snapshot(page);
      const box = await page.locator(".view-canvas").boundingBox();
      const [cx, cy] = [box.x + box.width / 2, box.y + box.height / 2];
      await page.mouse.move(cx, cy);
      await page.mouse.down();
      const t0 = await now(page);
      // A two-second drag: 120 moves of 3 px, one every ~16 ms.
      for (let i = 1; i <= 120; i++) {
        await page.mouse.move(cx + 3 * i - 180, cy + i * 0.5, { steps: 1 });
        await page.waitForTimeout(16);
      }
      const t1 = await now(page);
      await page.mouse.up();
      const full = await fullFrameAfter(page, t1);
      const during = await page.evaluate(([a, b]) => window.brickcast.frames.filter((f) => f.t > a && f.t <= b), [t0, t1]);
      const interactive = during.filter((f) => f.interactive);
      assert.ok(interactive.length >= 5, `${interactive.length} frames while dragging`);
      metrics.drag_fps = +((1000 * during.length) / (t1 - t0)).toFixed(1);
      const ms = interactive.map((f) => f.render_ms + f.encode_ms).sort((a, b) => a - b);
      metrics.drag_ms_per_frame_median = +ms[Math.floor(ms.length / 2)].toFixed(1);
      metrics.drag_scale_median = +interactive.map((f) => f.scale).sort((a, b) => a - b)[Math.floor(interactive.length / 2)].toFixed(2);
      metrics.full_frame_ms = +(full.render_ms + full.encode_ms).toFixed(1);
      assert.equal(full.width, CANVAS);
      const after = await snapshot(page);
      assert.ok(difference(before, after) > 2, `the image changed by only ${difference(before, after).toFixed(2)}`);
      await page.screenshot({ path: join(shots, "2-after-drag.png") });
    });

    await t.test("choosing presets changes the image", async () => {
      let prev = await snapshot(page);
      for (const name of ["skin", "bone"]) {
        const t0 = await now(page);
        await page.selectOption("#preset", name);
        await fullFrameAfter(page, t0);
        const s = await snapshot(page);
        assert.ok(difference(prev, s) > 1, `${name}: changed by only ${difference(prev, s).toFixed(2)}`);
        await page.screenshot({ path: join(shots, `3-preset-${name}.png`) });
        prev = s;
      }
    });

    await t.test("moving an opacity point changes the image, and the full-quality frame follows fast", async () => {
      const info = await page.evaluate(() => fetch("/api/info").then((r) => r.json()));
      const presets = await page.evaluate(() => fetch("/api/presets").then((r) => r.json()));
      const bone = presets.find((p) => p.name === "bone").tf;
      // The point of bone at 300 HU (α 0.35): where the editor draws it (editor.ts geometry).
      const [v, a] = bone.opacities.find((o) => o[0] === 300);
      const box = await page.locator(".tf-canvas").boundingBox();
      const { lo, hi } = info.histogram;
      const x = box.x + 6 + ((v - lo) / (hi - lo)) * (box.width - 12);
      const y = box.y + 6 + (1 - Math.sqrt(a)) * (132 - 12);
      const before = await snapshot(page);
      await page.mouse.move(x, y);
      await page.mouse.down();
      for (let i = 1; i <= 10; i++) {
        await page.mouse.move(x - 6 * i, y - 3 * i);
        await page.waitForTimeout(16);
      }
      const t0 = await now(page);
      await page.mouse.up();
      const full = await fullFrameAfter(page, t0);
      metrics.tf_edit_to_full_frame_ms = Math.round(full.t - t0);
      const after = await snapshot(page);
      assert.ok(difference(before, after) > 1, `changed by only ${difference(before, after).toFixed(2)}`);
      assert.equal(await page.inputValue("#preset"), "custom");
      await page.screenshot({ path: join(shots, "4-opacity-point-moved.png") });
    });

    await t.test("keyboard: standard views and reset", async () => {
      const before = await snapshot(page);
      let t0 = await now(page);
      await page.locator(".view-canvas").focus();
      await page.keyboard.press("l");
      await fullFrameAfter(page, t0);
      const left = await snapshot(page);
      assert.ok(difference(before, left) > 1);
      await page.screenshot({ path: join(shots, "5-left-view.png") });
      t0 = await now(page);
      await page.keyboard.press("0");
      await fullFrameAfter(page, t0);
    });

    await t.test("MIP switches a preset to the grey ramp, composite switches back", async () => {
      let t0 = await now(page);
      await page.selectOption("#preset", "bone");
      await fullFrameAfter(page, t0);
      const bone = await snapshot(page);
      t0 = await now(page);
      await page.selectOption("#blend", "mip");
      await fullFrameAfter(page, t0);
      assert.equal(await page.inputValue("#preset"), "ct-gray");
      const mip = await snapshot(page);
      assert.ok(mip.lit > 0.05 && difference(bone, mip) > 1);
      await page.screenshot({ path: join(shots, "6-mip.png") });
      t0 = await now(page);
      await page.selectOption("#blend", "composite");
      await fullFrameAfter(page, t0);
      assert.equal(await page.inputValue("#preset"), "bone");
    });

    /** The tab's state as the page holds it (window.brickcast.state). */
    const state = () => page.evaluate(() => window.brickcast.state());
    /** Runs `act`, then waits for the full-quality frame after it. */
    const framed = async (act) => {
      const t0 = await now(page);
      await act();
      return fullFrameAfter(page, t0);
    };

    await t.test("nearest interpolation sends render.interpolation and changes the image; trilinear brings it back", async () => {
      const before = await snapshot(page);
      await framed(() => page.selectOption("#interpolation", "nearest"));
      assert.equal((await state()).render.interpolation, "nearest");
      const nearest = await snapshot(page);
      assert.ok(difference(before, nearest) > 0.1, "nearest changed the image");
      await page.screenshot({ path: join(shots, "6a-nearest.png") });
      await framed(() => page.selectOption("#interpolation", "linear"));
      assert.equal((await state()).render.interpolation, "linear");
      assert.ok(difference(before, await snapshot(page)) < 0.1, "trilinear is the first image again");
    });

    await t.test("the preset list groups brickcast's and 3D Slicer's; a Slicer preset sets shading and lighting", async () => {
      const presets = await page.evaluate(() => fetch("/api/presets").then((r) => r.json()));
      const slicer = presets.filter((p) => p.origin === "slicer");
      assert.equal(slicer.length, 25);
      const listed = await page.$$eval('#preset optgroup[label="3D Slicer"] option', (os) => os.map((o) => [o.value, o.title]));
      assert.deepEqual(listed, slicer.map((p) => [p.name, p.description]));
      assert.equal(await page.locator('#preset optgroup[label="brickcast"] option').count(), presets.length - 25);
      for (const name of ["CT-Coronary-Arteries", "CT-AAA"]) {
        const p = slicer.find((q) => q.name === name);
        const before = await snapshot(page);
        await framed(() => page.selectOption("#preset", name));
        assert.equal(await page.isChecked("#shading"), p.tf.shading, `${name}: the shading box`);
        const s = await state();
        assert.equal(s.render.shading, p.tf.shading);
        assert.deepEqual(s.render.lighting, p.tf.lighting);
        assert.deepEqual(s.tf, p.tf);
        assert.equal(await page.inputValue("#light-specular-power"), String(p.tf.lighting.specular_power));
        assert.ok(difference(before, await snapshot(page)) > 1, `${name} changed the image`);
        await page.screenshot({ path: join(shots, `6b-slicer-${name}.png`) });
      }
      // The user may still toggle shading after.
      await framed(() => page.click("#shading"));
      assert.equal((await state()).render.shading, false);
    });

    await t.test("a lighting slider sends the lighting and a new frame follows", async () => {
      await framed(() => page.click("#shading")); // lighting shows only when shaded
      assert.equal((await state()).render.shading, true);
      const before = await snapshot(page);
      const header = await framed(() =>
        page.$eval("#light-ambient", (e) => {
          e.value = "1";
          e.dispatchEvent(new Event("input"));
          e.dispatchEvent(new Event("change"));
        }),
      );
      assert.equal(header.type, "frame");
      assert.equal((await state()).render.lighting.ambient, 1);
      assert.ok(difference(before, await snapshot(page)) > 1, "ambient 1 changed the image");
    });

    await t.test("Save .vp.json and JSON, then Load them back: the same function, shading and lighting", async () => {
      // Shading off, unlike CT-AAA: what is saved is what is set.
      await framed(() => page.click("#shading"));
      for (const [button, ext] of [
        ["#tf-save-vp", ".vp.json"],
        ["#tf-save-json", ".json"],
      ]) {
        const saved = await state();
        const [download] = await Promise.all([page.waitForEvent("download"), page.click(button)]);
        assert.equal(download.suggestedFilename(), `CT-AAA${ext}`);
        const path = join(shots, `CT-AAA${ext}`);
        await download.saveAs(path);
        await framed(() => page.selectOption("#preset", "bone"));
        assert.notDeepEqual((await state()).tf.opacities, saved.tf.opacities);
        await framed(() => page.setInputFiles("#tf-file", path));
        const s = await state();
        for (const k of ["colors", "opacities", "gradient_opacities", "unit_distance"]) assert.deepEqual(s.tf[k], saved.tf[k], `${ext}: ${k}`);
        assert.equal(saved.render.shading, false);
        assert.equal(s.render.shading, false, `${ext}: the shading as it was set`);
        assert.deepEqual(s.render.lighting, saved.render.lighting, `${ext}: the lighting as it was set`);
        assert.equal(await page.inputValue("#preset"), "custom");
        assert.equal(await page.textContent('#preset option[value="custom"]'), `CT-AAA${ext}`);
      }
    });

    await t.test("Load of a presets .xml with several volume properties offers them to pick from", async () => {
      const presets = await page.evaluate(() => fetch("/api/presets").then((r) => r.json()));
      await page.setInputFiles("#tf-file", join(repo, "crates/core/presets/slicer-presets.xml"));
      await page.waitForSelector("#tf-pick", { state: "visible" });
      assert.equal(await page.locator("#tf-pick option").count(), 26);
      await framed(() => page.selectOption("#tf-pick", "CT-Bone"));
      assert.deepEqual((await state()).tf, presets.find((p) => p.name === "CT-Bone").tf);
      assert.equal(await page.textContent('#preset option[value="custom"]'), "CT-Bone");
      await framed(() => page.selectOption("#preset", "bone"));
      assert.deepEqual((await state()).render.lighting, (await page.evaluate(() => fetch("/api/info").then((r) => r.json()))).default_lighting);
    });

    await t.test("crop slider and clip plane cut the volume", async () => {
      const before = await snapshot(page);
      let t0 = await now(page);
      await page.$eval("#crop-x1", (e) => {
        e.value = "500";
        e.dispatchEvent(new Event("input"));
        e.dispatchEvent(new Event("change"));
      });
      await fullFrameAfter(page, t0);
      const cropped = await snapshot(page);
      assert.ok(difference(before, cropped) > 1, `crop changed by only ${difference(before, cropped).toFixed(2)}`);
      await page.screenshot({ path: join(shots, "7-cropped.png") });
      t0 = await now(page);
      await page.check("#clip-plane");
      await fullFrameAfter(page, t0);
      const clipped = await snapshot(page);
      assert.ok(difference(cropped, clipped) > 1, `clip plane changed by only ${difference(cropped, clipped).toFixed(2)}`);
      await page.screenshot({ path: join(shots, "8-clipped.png") });
      await page.click("#clip-reset");
    });

    await t.test("Save PNG downloads a full-size still", async () => {
      const t0 = Date.now();
      const [download] = await Promise.all([page.waitForEvent("download", { timeout: 120_000 }), page.click("#save-png")]);
      metrics.still_ms = Date.now() - t0;
      assert.match(download.suggestedFilename(), /\.png$/);
      const path = join(shots, "9-still.png");
      await download.saveAs(path);
      const png = readFileSync(path);
      assert.deepEqual([...png.subarray(1, 4)], [0x50, 0x4e, 0x47]);
      assert.equal(png.readUInt32BE(16), CANVAS);
    });

    // Every full-quality frame of the session (the views above), for the figures.
    const fulls = await page.evaluate(() => window.brickcast.frames.filter((f) => !f.interactive).map((f) => f.render_ms + f.encode_ms));
    fulls.sort((a, b) => a - b);
    metrics.full_frames = fulls.length;
    metrics.full_frame_ms_median = +fulls[Math.floor(fulls.length / 2)].toFixed(1);

    await t.test("the console shows no errors", () => {
      assert.deepEqual(consoleErrors, []);
    });

    await t.test("a .vp file with a lying count is refused with core's reason, and nothing changes", async () => {
      const path = join(shots, "lying.vp");
      writeFileSync(path, "1\n1\n0.9\n0.1\n0.2\n10\n6 0 0 100 1\n4 0 1 255 1\n8 0 0 0 0 100 1 1 1\n");
      const before = await state();
      await page.setInputFiles("#tf-file", path);
      await page.waitForFunction(() => window.brickcast.errors.length > 0, null, { timeout: 10_000 });
      assert.match(await page.evaluate(() => window.brickcast.errors.at(-1)), /lying\.vp: .*count says 6/);
      assert.deepEqual((await state()).tf, before.tf);
    });
  } finally {
    writeFileSync(join(shots, "metrics.json"), JSON.stringify(metrics, null, 2) + "\n");
    console.log("metrics:", JSON.stringify(metrics));
    await browser.close();
    proc.kill("SIGINT");
  }
});

test("a series with an unreadable file shows the load's warning in a banner; the intact series shows none", { timeout: 300_000 }, async (t) => {
  const dir = mkdtempSync(join(tmpdir(), "brickcast-e2e-series-"));
  const files = writeSeries(dir, 32, 64);
  const browser = await launchBrowser();
  const servers = [];
  /** A page on a fresh `brickcast view DIR`, its first frame drawn. */
  const open = async () => {
    const { url, proc } = await startServer([dir]);
    servers.push(proc);
    const page = await browser.newPage({ viewport: { width: CANVAS + PANEL, height: CANVAS } });
    await page.goto(url);
    await firstFrame(page);
    const info = await page.evaluate(() => fetch("/api/info").then((r) => r.json()));
    return { page, info };
  };
  try {
    await t.test("the intact series: no warning, no banner", async () => {
      const { page, info } = await open();
      assert.deepEqual(info.warnings, []);
      assert.match(await page.textContent("#info-dims"), /64 × 64 × 32/);
      assert.equal(await page.locator("#warnings").count(), 0);
    });
    await t.test("its last file corrupted: the banner above the image names the warning", async () => {
      corrupt(files.at(-1));
      const { page, info } = await open();
      assert.equal(info.warnings.length, 1, JSON.stringify(info.warnings));
      assert.match(await page.textContent("#info-dims"), /64 × 64 × 31/);
      const banner = page.locator("#warnings");
      assert.ok(await banner.isVisible(), "the banner is visible");
      assert.equal(await banner.getAttribute("role"), "alert");
      const items = await banner.locator("li").allTextContents();
      assert.equal(items.length, 1);
      assert.match(items[0], /^1 DICOM file\(s\) in the folder could not be read and were skipped: the series may be missing slices$/);
      assert.equal(`warning: ${items[0]}`, info.warnings[0]);
      // Above the image, not over it.
      const [b, c] = [await banner.boundingBox(), await page.locator(".view-canvas").boundingBox()];
      assert.ok(b.y < c.y && b.y + b.height <= c.y + 0.5, `banner ${JSON.stringify(b)}, canvas ${JSON.stringify(c)}`);
      await page.screenshot({ path: join(shots, "10-warning-banner.png") });
      await page.click(".warnings-close");
      assert.equal(await banner.count(), 0, "the banner can be dismissed");
    });
  } finally {
    await browser.close();
    for (const p of servers) p.kill("SIGINT");
    rmSync(dir, { recursive: true, force: true });
  }
});

test("with --token: refused without it, served after ?token=, the cookie carries it on reload", { timeout: 300_000 }, async (t) => {
  const token = `e2e-${randomBytes(12).toString("hex")}`;
  const { url, proc } = await startServer(["--token", token, "--phantom-size", "64,64,64"]);
  assert.ok(url.endsWith(`/?token=${token}`), url);
  const base = url.slice(0, url.indexOf("?"));
  const browser = await launchBrowser();
  try {
    const context = await browser.newContext({ viewport: { width: CANVAS + PANEL, height: CANVAS } });
    const page = await context.newPage();
    const consoleErrors = [];
    page.on("console", (m) => m.type() === "error" && consoleErrors.push(m.text()));
    page.on("pageerror", (e) => consoleErrors.push(String(e)));

    await t.test("without the token the page is refused and no cookie is set", async () => {
      const r = await page.goto(base);
      assert.equal(r.status(), 403);
      assert.match(await page.textContent("body"), /token/);
      assert.ok(!(await page.content()).includes(token), "the refusal does not echo the token");
      assert.deepEqual(await context.cookies(), []);
    });

    await t.test("with ?token=: the cookie is set, the token leaves the address bar, a frame comes over the WebSocket", async () => {
      consoleErrors.length = 0; // the 403 above may have logged one
      const r = await page.goto(url);
      assert.equal(r.status(), 200);
      assert.equal(page.url(), base);
      const cookies = await context.cookies();
      assert.equal(cookies.length, 1, JSON.stringify(cookies));
      assert.equal(cookies[0].value, token);
      assert.ok(cookies[0].httpOnly && cookies[0].sameSite === "Strict", JSON.stringify(cookies[0]));
      await firstFrame(page);
      assert.equal(await page.evaluate(() => window.brickcast.status), "open");
      const s = await snapshot(page);
      assert.ok(s.lit > 0.05, `only ${(100 * s.lit).toFixed(1)} % of the frame is lit`);
    });

    await t.test("a reload without the query is served on the cookie, WebSocket included", async () => {
      const r = await page.reload();
      assert.equal(r.status(), 200);
      assert.equal(page.url(), base);
      await firstFrame(page);
      assert.equal(await page.evaluate(() => window.brickcast.status), "open");
      assert.deepEqual(consoleErrors, []);
    });

    await t.test("a browser without the cookie is refused, its WebSocket too", async () => {
      const other = await browser.newContext();
      const p = await other.newPage();
      assert.equal((await p.goto(base)).status(), 403);
      const ws = await p.evaluate(
        (u) =>
          new Promise((done) => {
            const w = new WebSocket(u);
            w.onopen = () => done("open");
            w.onerror = () => done("refused");
          }),
        `${base.replace(/^http/, "ws")}ws`,
      );
      assert.equal(ws, "refused");
      await other.close();
    });
  } finally {
    await browser.close();
    proc.kill("SIGINT");
  }
});

/** Writes a 48³ CT (a ball of 300 HU in air) and a Slicer .seg.nrrd on its
 * grid with two segments side by side along x, "liver" (1) and "kidney"
 * (2), into `dir`; returns their paths. */
function writeLabelled(dir) {
  const n = 48;
  const header = (type, extra = "") =>
    `NRRD0004\ntype: ${type}\ndimension: 3\nspace: left-posterior-superior\nsizes: ${n} ${n} ${n}\n` +
    `space directions: (1,0,0) (0,1,0) (0,0,1)\nkinds: domain domain domain\nendian: little\nencoding: raw\nspace origin: (0,0,0)\n${extra}\n`;
  const ct = Buffer.alloc(2 * n ** 3);
  const seg = Buffer.alloc(n ** 3);
  for (let k = 0; k < n; k++) {
    for (let j = 0; j < n; j++) {
      for (let i = 0; i < n; i++) {
        const at = i + n * (j + n * k);
        const r = Math.hypot(i - 23.5, j - 23.5, k - 23.5);
        ct.writeInt16LE(r < 20 ? 300 : -1000, 2 * at);
        if (j >= 12 && j < 36 && k >= 12 && k < 36) seg[at] = i >= 8 && i < 24 ? 1 : i >= 24 && i < 40 ? 2 : 0;
      }
    }
  }
  const segments =
    "Segment0_ID:=Segment_1\nSegment0_Name:=liver\nSegment0_Color:=0.9 0.3 0.2\nSegment0_LabelValue:=1\nSegment0_Layer:=0\n" +
    "Segment1_ID:=Segment_2\nSegment1_Name:=kidney\nSegment1_Color:=0.2 0.5 0.9\nSegment1_LabelValue:=2\nSegment1_Layer:=0\n";
  const volume = join(dir, "ct.nrrd");
  const labels = join(dir, "labels.seg.nrrd");
  writeFileSync(volume, Buffer.concat([Buffer.from(header("short")), ct]));
  writeFileSync(labels, Buffer.concat([Buffer.from(header("unsigned char", segments)), seg]));
  return { volume, labels };
}

test("with --labels: the label panel lists them, hiding one changes the frame, hovering names the label", { timeout: 300_000 }, async (t) => {
  const dir = mkdtempSync(join(tmpdir(), "brickcast-e2e-labels-"));
  const { volume, labels } = writeLabelled(dir);
  const { url, proc } = await startServer([volume, "--labels", labels, "--label-mode", "alone"]);
  const browser = await launchBrowser();
  try {
    const page = await browser.newPage({ viewport: { width: CANVAS + PANEL, height: CANVAS } });
    const consoleErrors = [];
    page.on("console", (m) => m.type() === "error" && consoleErrors.push(m.text()));
    page.on("pageerror", (e) => consoleErrors.push(String(e)));
    await page.goto(url);
    await firstFrame(page);
    const box = await page.locator(".view-canvas").boundingBox();
    /** The label the readout names at (fx, fy) of the canvas: the pointer
     * leaves the canvas first, so the readout is the answer for this point. */
    const hover = async (fx, fy) => {
      await page.mouse.move(CANVAS + PANEL / 2, CANVAS / 2);
      await page.waitForSelector("#label-readout.hidden", { state: "attached", timeout: 10_000 });
      await page.mouse.move(box.x + fx * box.width, box.y + fy * box.height);
      await page.waitForSelector("#label-readout:not(.hidden)", { timeout: 10_000 });
      return page.textContent("#label-readout");
    };

    await t.test("the panel lists both labels with their voxel counts; the search filters by name", async () => {
      const panel = page.locator("#label-panel");
      assert.ok(await panel.isVisible(), "the label panel is shown");
      const items = panel.locator(".label-item");
      assert.equal(await items.count(), 2);
      const text = await items.allTextContents();
      assert.match(text[0], /liver/);
      assert.match(text[0], /9,216 vx · 9\.22 mL/);
      assert.match(text[1], /kidney/);
      await page.fill("#label-search", "KID");
      assert.deepEqual(await panel.locator(".label-item:not(.hidden) .label-name").allTextContents(), ["kidney"]);
      await page.fill("#label-search", "");
      assert.equal(await panel.locator(".label-item:not(.hidden)").count(), 2);
      assert.equal(await page.inputValue("#label-mode"), "alone");
      await page.screenshot({ path: join(shots, "11-labels.png") });
    });

    let sides;
    await t.test("hovering names the label under the cursor, and nothing beside the labels", async () => {
      sides = [await hover(0.38, 0.5), await hover(0.62, 0.5)];
      assert.deepEqual([...sides].sort(), ["kidney (2)", "liver (1)"]);
      assert.equal(await hover(0.5, 0.08), "no label");
    });

    await t.test("hiding a label changes the frame; where it was, nothing is picked", async () => {
      const before = await snapshot(page);
      const t0 = await now(page);
      await page.uncheck("#label-visible-1");
      await fullFrameAfter(page, t0);
      const after = await snapshot(page);
      assert.ok(difference(before, after) > 2, `the image changed by only ${difference(before, after).toFixed(2)}`);
      assert.ok(after.lit < before.lit * 0.8, `lit ${before.lit.toFixed(3)} → ${after.lit.toFixed(3)}`);
      const liverSide = sides[0] === "liver (1)" ? 0.38 : 0.62;
      assert.equal(await hover(liverSide, 0.5), "no label");
      await page.screenshot({ path: join(shots, "12-label-hidden.png") });
    });

    await t.test("solo shows only that label, even a hidden one", async () => {
      const t0 = await now(page);
      await page.click("#label-solo-1");
      await fullFrameAfter(page, t0);
      const liverSide = sides[0] === "liver (1)" ? 0.38 : 0.62;
      assert.equal(await hover(liverSide, 0.5), "liver (1)");
      assert.equal(await hover(1 - liverSide, 0.5), "no label");
      assert.deepEqual(consoleErrors, []);
    });
  } finally {
    await browser.close();
    proc.kill("SIGINT");
    rmSync(dir, { recursive: true, force: true });
  }
});
