// Tiny DOM helpers: the UI is plain elements, no framework.

type Attrs = Record<string, string | number | boolean | undefined>;

export function el<K extends keyof HTMLElementTagNameMap>(
  tag: K,
  attrs: Attrs = {},
  ...children: (Node | string | null)[]
): HTMLElementTagNameMap[K] {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === false) continue;
    if (k === "class") e.className = String(v);
    else if (k === "text") e.textContent = String(v);
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children) if (c !== null) e.append(c);
  return e;
}

export function section(title: string, ...children: (Node | null)[]): HTMLElement {
  return el("section", { class: "panel-section" }, el("h2", { text: title }), ...children);
}

export function row(label: string, ...children: Node[]): HTMLElement {
  return el("label", { class: "row" }, el("span", { class: "row-label", text: label }), ...children);
}

export function select<T extends string>(id: string, options: [T, string][], value: T, onChange: (v: T) => void): HTMLSelectElement {
  const s = el("select", { id });
  for (const [v, label] of options) s.append(el("option", { value: v, text: label }));
  s.value = value;
  s.addEventListener("change", () => onChange(s.value as T));
  return s;
}

export function checkbox(id: string, checked: boolean, onChange: (v: boolean) => void): HTMLInputElement {
  const c = el("input", { id, type: "checkbox" });
  c.checked = checked;
  c.addEventListener("change", () => onChange(c.checked));
  return c;
}

export function button(text: string, title: string, onClick: () => void, attrs: Attrs = {}): HTMLButtonElement {
  const b = el("button", { type: "button", title, text, ...attrs });
  b.addEventListener("click", onClick);
  return b;
}

/** How long a download's object URL stays valid. */
const REVOKE_AFTER_MS = 10_000;

/** Downloads `blob` as a file called `name`. */
export function download(blob: Blob, name: string): void {
  const a = el("a", { href: URL.createObjectURL(blob), download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), REVOKE_AFTER_MS);
}

/** `text` as a file-name stem: letters, digits, '.', '-' and '_'. */
export function fileStem(text: string): string {
  return text.replace(/[^\w.-]+/g, "_");
}
