// One WebSocket to the server. Updates are merged and sent at most once per
// animation frame (the server coalesces too, so nothing queues); the full
// state is re-sent after a reconnect.

import { FrameHeader, PickReply, Sections, unpack } from "./protocol";

export type Status = "connecting" | "open" | "closed";

export interface ConnectionEvents {
  frame(header: FrameHeader, image: Blob): void;
  error(message: string): void;
  status(s: Status): void;
  /** The answer to the latest `pick` (older answers are dropped). */
  pick(reply: PickReply): void;
}

export class Connection {
  private ws: WebSocket | null = null;
  private pending: Partial<Sections> = {};
  private interactive = false;
  private scheduled = false;
  private seq = 0;
  private retry = 250;
  private stills = new Map<number, (r: { header: FrameHeader; image: Blob }) => void>();
  private lastPick = 0;

  constructor(
    private url: string,
    private full: () => Sections,
    private on: ConnectionEvents,
  ) {
    this.open();
  }

  /** Queues `sections`; `interactive` while the user drags. */
  update(sections: Partial<Sections>, interactive: boolean): void {
    Object.assign(this.pending, sections);
    this.interactive = interactive;
    if (!interactive) {
      // The end of a gesture goes out at once, so the full-quality frame starts early.
      this.flush();
      return;
    }
    if (!this.scheduled) {
      this.scheduled = true;
      // Hidden pages get no animation frames; a timer keeps them going.
      if (document.hidden) setTimeout(() => this.flush(), 16);
      else requestAnimationFrame(() => this.flush());
    }
  }

  /** A full-quality PNG of the current state at `size`. */
  still(size: [number, number]): Promise<{ header: FrameHeader; image: Blob }> {
    this.flush();
    const seq = ++this.seq;
    this.send({ type: "still", seq, size });
    return new Promise((resolve) => this.stills.set(seq, resolve));
  }

  /** Asks which label is under pixel (x, y) of the frame; the answer goes to `on.pick`. */
  pick(x: number, y: number): void {
    this.flush();
    const seq = ++this.seq;
    if (this.send({ type: "pick", seq, x, y })) this.lastPick = seq;
  }

  private flush(): void {
    this.scheduled = false;
    if (Object.keys(this.pending).length === 0) return;
    if (!this.send({ type: "update", seq: ++this.seq, interactive: this.interactive, ...this.pending })) return;
    this.pending = {};
  }

  private send(msg: object): boolean {
    if (!this.ws || this.ws.readyState !== WebSocket.OPEN) return false;
    this.ws.send(JSON.stringify(msg));
    return true;
  }

  private open(): void {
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
    ws.onmessage = (ev: MessageEvent) => {
      if (typeof ev.data === "string") {
        const m = JSON.parse(ev.data) as { type: string; message: string };
        if (m.type === "error") this.on.error(m.message);
        else if (m.type === "pick" && (m as unknown as PickReply).seq === this.lastPick) this.on.pick(m as unknown as PickReply);
        return;
      }
      const r = unpack(ev.data as ArrayBuffer);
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
      this.retry = Math.min(this.retry * 2, 5000);
    };
  }
}
