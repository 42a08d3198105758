#!/usr/bin/env python3
"""Soak of `brickcast view`: mixed clients for a while, the server watched.

Starts `brickcast view` (the built-in phantom, a free port) and runs, at once:

* one good tab that drags (interactive updates at ~30 Hz, a release every
  few seconds), whose frame latency (update sent -> frame showing it) is
  recorded;
* two more tabs that drag and reconnect now and then;
* a malformed client: bad JSON, unknown fields, binary, oversized (100 KB:
  an error; 4 MiB: closed with 1009), garbage instead of a handshake;
* slow-header sockets (a byte a second), silent sockets, mute WebSockets
  (handshake, then nothing: no pong), a flood past the connection cap;
* clients that vanish mid-frame (ask for a frame or a 2048^2 still, reset);
* a burst of 4096^2 stills now and then.

Every second it samples the server's RSS and open file descriptors and the
good tab's latency; at the end it checks that nothing grew without bound and
that the good tab kept its frame rate, writes a CSV and prints a summary.
Only the standard library: the WebSocket client is the minimum RFC 6455 needs.

    python3 bench/soak.py --bin target/release/brickcast --duration 120
"""

import argparse
import asyncio
import base64
import csv
import json
import os
import random
import re
import signal
import socket
import statistics
import struct
import subprocess
import sys
import time

# ---------------------------------------------------------------- WebSocket


class Closed(Exception):
    pass


class WS:
    """A client WebSocket: text out, (opcode, payload) in; answers pings."""

    def __init__(self, reader, writer):
        self.r, self.w = reader, writer

    @classmethod
    async def open(cls, port):
        r, w = await handshake(port)
        head = await r.readuntil(b"\r\n\r\n")
        if not head.startswith(b"HTTP/1.1 101"):
            w.close()
            raise Closed(head.split(b"\r\n")[0].decode(errors="replace"))
        return cls(r, w)

    async def send(self, payload, opcode=1):
        if isinstance(payload, str):
            payload = payload.encode()
        n = len(payload)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 1 << 16:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        self.w.write(head + mask + _mask(payload, mask))
        await self.w.drain()

    async def recv(self):
        while True:
            b0, b1 = await self.r.readexactly(2)
            n = b1 & 0x7F
            if n == 126:
                (n,) = struct.unpack(">H", await self.r.readexactly(2))
            elif n == 127:
                (n,) = struct.unpack(">Q", await self.r.readexactly(8))
            payload = await self.r.readexactly(n)
            op = b0 & 0x0F
            if op == 9:  # ping: pong, as a browser does
                await self.send(payload, opcode=10)
                continue
            if op == 8:
                code = struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else None
                raise Closed(f"close {code} {payload[2:].decode(errors='replace')}")
            return op, payload

    def reader(self):
        """A task that reads everything into a queue (cancelling a read
        midway would lose the stream's place); None when closed."""
        q = asyncio.Queue()

        async def run():
            try:
                while True:
                    q.put_nowait(await self.recv())
            except (Closed, ConnectionError, asyncio.IncompleteReadError, OSError):
                q.put_nowait(None)

        return q, asyncio.create_task(run())

    def reset(self):
        """Vanish: RST instead of FIN, nothing more read or written."""
        sock = self.w.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        self.w.transport.abort()

    def close(self):
        self.w.close()


async def handshake(port):
    """A connection that has sent a WebSocket upgrade request."""
    r, w = await asyncio.open_connection("127.0.0.1", port)
    key = base64.b64encode(os.urandom(16)).decode()
    w.write(
        (
            f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    await w.drain()
    return r, w


def _mask(payload, mask):
    m = int.from_bytes(mask * ((len(payload) + 3) // 4), "little")
    p = int.from_bytes(payload + bytes(-len(payload) % 4), "little")
    return (p ^ m).to_bytes(len(payload) + (-len(payload) % 4), "little")[: len(payload)]


def header(payload):
    n = struct.unpack("<I", payload[:4])[0]
    return json.loads(payload[4 : 4 + n])


# ---------------------------------------------------------------- clients


class Stats:
    def __init__(self):
        self.latency = []  # (time, ms) of the good tab
        self.frames = 0
        self.counts = {}

    def count(self, what):
        self.counts[what] = self.counts.get(what, 0) + 1


def update(seq, az, interactive, size=(512, 512)):
    return json.dumps(
        {"type": "update", "seq": seq, "interactive": interactive, "size": list(size), "view": {"azimuth": az, "elevation": 15}}
    )


async def good_tab(port, stats, stop):
    """Drags as a user does: an update, the frame that shows it, the next."""
    ws = await WS.open(port)
    q, reader = ws.reader()
    seq, az = 0, 0.0

    async def frame_of(seq, timeout):
        while True:
            m = await asyncio.wait_for(q.get(), timeout)
            if m is None:
                raise Closed("the good tab was closed")
            if m[0] == 2 and header(m[1])["seq"] >= seq:
                return

    while not stop.is_set():
        for _ in range(90):  # a 3 s drag
            seq += 1
            az += 2.0
            t0 = time.monotonic()
            await ws.send(update(seq, az, True))
            await frame_of(seq, 120)
            stats.latency.append((time.time(), (time.monotonic() - t0) * 1e3))
            stats.frames += 1
            await asyncio.sleep(max(0.0, 1 / 30 - (time.monotonic() - t0)))
            if stop.is_set():
                break
        seq += 1
        await ws.send(update(seq, az, False))
        await frame_of(seq, 120)
        await asyncio.sleep(0.5)
        while not q.empty():
            q.get_nowait()
    reader.cancel()
    ws.close()


async def forever(name, stats, stop, body, pause=0.5, first=0.0):
    """Runs `body` again and again (the first time after `first` seconds),
    counting how each round ended."""
    await asyncio.sleep(first)
    while not stop.is_set():
        try:
            await body()
            stats.count(f"{name}: ok")
        except (Closed, ConnectionError, asyncio.IncompleteReadError, asyncio.TimeoutError, OSError) as e:
            stats.count(f"{name}: {type(e).__name__} {str(e)[:40]}")
        await asyncio.sleep(pause)


async def dragger(port, stop):
    ws = await WS.open(port)
    _, reader = ws.reader()
    seq = 0
    for _ in range(random.randint(20, 200)):
        seq += 1
        await ws.send(update(seq, seq * 3.0, True, (384, 256)))
        await asyncio.sleep(1 / 30)
        if stop.is_set() or reader.done():
            break
    reader.cancel()
    ws.close()


async def malformed(port):
    ws = await WS.open(port)
    for bad in [
        "{",
        '{"type": "update", "bogus": 1}',
        '{"type": "update", "size": [99999, 2]}',
        '{"type": "update", "view": {"zoom": NaN}}',
        '{"type": "explode"}',
        '{"type": "update", "pad": "' + "x" * 100_000 + '"}',
    ]:
        await ws.send(bad)
        op, p = await asyncio.wait_for(ws.recv(), 10)
        assert op == 1 and b"error" in p, p[:80]
    await ws.send(b"\x00\x01", opcode=2)
    await asyncio.wait_for(ws.recv(), 10)
    # Far over the limit: the server closes (1009) while this is still
    # being sent, so a reset is the expected end too.
    try:
        await ws.send("x" * (4 << 20))
        await asyncio.wait_for(ws.recv(), 10)
    except (Closed, ConnectionError):
        pass
    ws.close()
    # Not HTTP at all: a 400 or a reset.
    r, w = await asyncio.open_connection("127.0.0.1", port)
    try:
        w.write(os.urandom(2048))
        await w.drain()
        await asyncio.wait_for(r.read(), 15)
    except ConnectionError:
        pass
    w.close()


async def slow_header(port):
    r, w = await asyncio.open_connection("127.0.0.1", port)
    for b in f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nX-Slow: ".encode() + b"a" * 100:
        w.write(bytes([b]))
        await w.drain()
        await asyncio.sleep(1.0)
        if r.at_eof():
            break
    w.close()


async def silent(port):
    r, w = await asyncio.open_connection("127.0.0.1", port)
    await asyncio.wait_for(r.read(), 120)  # until the server drops it
    w.close()


async def mute(port):
    r, w = await handshake(port)
    while await asyncio.wait_for(r.read(4096), 300):  # pings, unanswered, then close
        pass
    w.close()


async def vanish(port):
    ws = await WS.open(port)
    if random.random() < 0.5:
        await ws.send(update(1, random.uniform(0, 360), False, (1024, 1024)))
    else:
        await ws.send(json.dumps({"type": "still", "seq": 1, "size": [2048, 2048]}))
    await asyncio.sleep(random.uniform(0.0, 0.3))
    ws.reset()


async def flood(port, n=100):
    """More sockets than the cap at once, for a few seconds."""
    socks = []
    for _ in range(n):
        try:
            socks.append(await asyncio.open_connection("127.0.0.1", port))
        except OSError:
            break
    await asyncio.sleep(3)
    for _, w in socks:
        w.close()


async def stills_burst(port):
    ws = await WS.open(port)
    for seq in range(1, 3):
        await ws.send(json.dumps({"type": "still", "seq": seq, "size": [4096, 4096]}))
        while True:
            op, p = await asyncio.wait_for(ws.recv(), 300)
            if op == 2:
                break
    ws.close()


# ---------------------------------------------------------------- watch


def rss_mb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def fds(pid):
    return len(os.listdir(f"/proc/{pid}/fd"))


async def sample(pid, stats, stop, rows, t0):
    last = 0
    while not stop.is_set():
        await asyncio.sleep(1.0)
        now = time.time()
        window = [ms for t, ms in stats.latency[last:]]
        last = len(stats.latency)
        rows.append(
            {
                "t_s": round(now - t0, 1),
                "rss_mb": round(rss_mb(pid), 1),
                "fds": fds(pid),
                "good_frames": len(window),
                "good_p50_ms": round(statistics.median(window), 1) if window else "",
                "good_max_ms": round(max(window), 1) if window else "",
            }
        )


async def soak(port, pid, duration, stats):
    stop = asyncio.Event()
    rows, t0 = [], time.time()
    tasks = [
        asyncio.create_task(good_tab(port, stats, stop)),
        asyncio.create_task(sample(pid, stats, stop, rows, t0)),
    ]
    for i in range(2):
        tasks.append(asyncio.create_task(forever(f"dragger{i}", stats, stop, lambda: dragger(port, stop))))
    tasks.append(asyncio.create_task(forever("malformed", stats, stop, lambda: malformed(port), 2.0)))
    for i in range(12):
        tasks.append(asyncio.create_task(forever("slow-header", stats, stop, lambda: slow_header(port), 0.1)))
        tasks.append(asyncio.create_task(forever("silent", stats, stop, lambda: silent(port), 0.1)))
    for i in range(6):
        tasks.append(asyncio.create_task(forever("mute-ws", stats, stop, lambda: mute(port), 0.1)))
    tasks.append(asyncio.create_task(forever("vanish", stats, stop, lambda: vanish(port), 1.0)))
    tasks.append(asyncio.create_task(forever("flood", stats, stop, lambda: flood(port), 60.0, 20.0)))
    tasks.append(asyncio.create_task(forever("stills", stats, stop, lambda: stills_burst(port), 120.0, 40.0)))
    await asyncio.sleep(duration)
    stop.set()
    await asyncio.sleep(1.5)
    for t in tasks:
        t.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    return rows


def verdict(rows, stats):
    """What must hold: the good tab kept its rate; RSS and fds are bounded.

    Quarters of the run are compared: the second (after warm-up) and the
    last. Frame rates are medians of per-second counts (a burst of stills
    holds the renderer for seconds: those seconds show as outliers, not as a
    trend); RSS is compared by its floor, what it falls back to.
    """
    n = len(rows)
    q = max(1, n // 4)
    first, last = rows[q : 2 * q], rows[-q:]
    fps = lambda rs: statistics.median(r["good_frames"] for r in rs)
    floor = lambda rs: min(r["rss_mb"] for r in rs)
    fd = lambda rs: max(r["fds"] for r in rs)
    lat = sorted(ms for _, ms in stats.latency)
    pct = lambda p: round(lat[int(p * (len(lat) - 1))], 1) if lat else None
    out = {
        "samples": n,
        "good_fps_median_second_quarter": fps(first),
        "good_fps_median_last_quarter": fps(last),
        "good_frames": len(lat),
        "good_latency_ms_p50_p95_p99": [pct(0.5), pct(0.95), pct(0.99)],
        "rss_mb_floor_second_quarter": floor(first),
        "rss_mb_floor_last_quarter": floor(last),
        "rss_mb_max": max(r["rss_mb"] for r in rows),
        "fds_max_second_quarter": fd(first),
        "fds_max_last_quarter": fd(last),
        "fds_max": max(r["fds"] for r in rows),
        "rounds": dict(sorted(stats.counts.items())),
    }
    problems = []
    if fps(first) < 1 or fps(last) < 1:
        problems.append("the good tab got less than a frame a second")
    if fps(last) < 0.5 * fps(first):
        problems.append("the good tab lost more than half its frame rate")
    if floor(last) > 1.25 * floor(first) + 64:
        problems.append("RSS grew")
    # The cap (64 connections) plus as many refusals bounds the sockets.
    if out["fds_max"] > 64 * 2 + 40:
        problems.append("open file descriptors beyond the connection caps")
    if fd(last) > fd(first) + 40:
        problems.append("open file descriptors grew")
    return out, problems


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="target/release/brickcast")
    ap.add_argument("--duration", type=float, default=120, help="seconds (default 120)")
    ap.add_argument("--phantom-size", default="256,256,256")
    ap.add_argument("--csv", help="write the samples here")
    ap.add_argument("--json", help="write the summary here")
    args = ap.parse_args()
    proc = subprocess.Popen(
        [args.bin, "view", "--no-browser", "--port", "0", "--phantom-size", args.phantom_size],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        if not m:
            sys.exit(f"soak: no URL from brickcast view: {line!r}")
        port = int(m.group(1))
        stats = Stats()
        rows = asyncio.run(soak(port, proc.pid, args.duration, stats))
        if proc.poll() is not None:
            sys.exit(f"soak: brickcast view exited with {proc.returncode}")
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    out, problems = verdict(rows, stats)
    out["cpu"] = cpu_name()
    out["date"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    out["duration_s"] = args.duration
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    if problems:
        sys.exit("soak FAILED: " + "; ".join(problems))
    print("soak passed")


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return f"{line.split(':', 1)[1].strip()} ({os.cpu_count()} CPUs visible)"
    except OSError:
        pass
    return "unknown"


if __name__ == "__main__":
    main()
