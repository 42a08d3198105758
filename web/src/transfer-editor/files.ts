// "Save" and "Load" of transfer functions. The page parses and writes no
// format itself: the server's /api/tf/* routes use core's readers and
// writers (crates/server/src/tf_files.rs). Save: brickcast's JSON or 3D
// Slicer's .vp.json, with the shading and lighting as currently set. Load:
// brickcast's JSON, .vp.json, .vp, or an MRML presets .xml (with several
// volume properties, a list to pick one from).

import { Info, TransferJson, postText } from "../api/protocol";
import { button, download, el, fileStem, row } from "../viewer/dom";

export interface TransferFileEvents {
  /** What a save writes: the function (with its shading and lighting) and a name for it. */
  current(): { tf: TransferJson; name: string };
  /** A file was read: apply `tf` (`label`: the file, or the volume property picked). */
  loaded(tf: TransferJson, label: string): void;
  error(message: string): void;
}

export class TransferFiles {
  readonly elements: HTMLElement[];
  private fileInput: HTMLInputElement;
  private pick: HTMLSelectElement;
  private pickRow: HTMLElement;
  /** The MRML file whose volume properties `pick` lists. */
  private pending: { name: string; text: string } | null = null;

  constructor(
    private info: Info,
    private on: TransferFileEvents,
  ) {
    this.fileInput = el("input", { type: "file", id: "tf-file", class: "hidden", accept: ".json,.vp,.xml,.mrml" });
    this.fileInput.addEventListener("change", () => {
      const f = this.fileInput.files?.[0];
      this.fileInput.value = ""; // the same file may be loaded again
      if (f) this.report(this.load(f));
    });
    this.pick = el("select", { id: "tf-pick", title: "volume property of the loaded file" });
    this.pick.addEventListener("change", () => {
      const p = this.pending;
      if (p && this.pick.value) this.report(this.apply(p.name, p.text, this.pick.value));
    });
    this.pickRow = row("Property", this.pick);
    this.pickRow.classList.add("hidden");
    const save = (format: "json" | "vp.json", text: string, title: string) =>
      button(text, title, () => this.report(this.save(format)), { id: `tf-save-${format === "json" ? "json" : "vp"}` });
    this.elements = [
      el(
        "div",
        { class: "buttons" },
        save("json", "Save JSON", "download the transfer function as brickcast JSON"),
        save("vp.json", "Save .vp.json", "download the transfer function as a 3D Slicer volume property"),
        button("Load…", "load a transfer function: brickcast .json, Slicer .vp.json, .vp or presets .xml", () => this.fileInput.click(), { id: "tf-load" }),
        this.fileInput,
      ),
      this.pickRow,
    ];
  }

  private report(p: Promise<void>): void {
    p.catch((e: unknown) => this.on.error(e instanceof Error ? e.message : String(e)));
  }

  private async save(format: "json" | "vp.json"): Promise<void> {
    const { tf, name: label } = this.on.current();
    const name = label.replace(/\.(vp\.json|json|vp|xml|mrml)$/i, "") || "transfer-function";
    const q = new URLSearchParams({ format, name });
    const text = await postText(`/api/tf/export?${q}`, JSON.stringify(tf));
    download(new Blob([text], { type: "application/json" }), `${fileStem(name)}.${format}`);
  }

  private async load(f: File): Promise<void> {
    const max = this.info.max_tf_file_bytes;
    if (f.size > max) throw new Error(`${f.name}: ${f.size} bytes is over the limit of ${max} for a transfer function`);
    const text = await f.text();
    this.pending = null;
    this.pickRow.classList.add("hidden");
    if (text.trimStart().startsWith("<")) {
      const names = JSON.parse(await postText("/api/tf/names", text).catch((e: Error) => Promise.reject(new Error(`${f.name}: ${e.message}`)))) as string[];
      if (names.length > 1) {
        this.offer(f.name, text, names);
        return;
      }
    }
    await this.apply(f.name, text, null);
  }

  /** Lists the volume properties of an MRML file; choosing one applies it. */
  private offer(name: string, text: string, names: string[]): void {
    this.pending = { name, text };
    this.pick.replaceChildren(el("option", { value: "", text: `${names.length} in ${name}: pick one` }), ...names.map((n) => el("option", { value: n, text: n })));
    this.pick.value = "";
    this.pickRow.classList.remove("hidden");
  }

  private async apply(name: string, text: string, pick: string | null): Promise<void> {
    const q = new URLSearchParams({ name });
    if (pick) q.set("pick", pick);
    const tf = JSON.parse(await postText(`/api/tf/import?${q}`, text)) as TransferJson;
    this.on.loaded(tf, pick ?? name);
  }
}
