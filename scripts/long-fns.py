#!/usr/bin/env python3
"""Lists Rust functions longer than a limit (default 100 lines).

Usage: scripts/long-fns.py [--max N] [DIR ...]   (default: crates python/src)
Exits 1 when any function is longer, so CI can hold the line (issue 12:
no function over ~100 lines). Counts from the `fn` line to its closing
brace, by brace depth (braces inside strings, chars and comments skipped).
"""
import re
import sys
from pathlib import Path

FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+\"[^\"]*\"\s+)?fn\s+(\w+)")


def strip(line, state):
    """Removes string/char literals and comments; `state` carries block comments."""
    out = []
    i = 0
    n = len(line)
    while i < n:
        if state["block"]:
            j = line.find("*/", i)
            if j < 0:
                return "".join(out)
            state["block"] = False
            i = j + 2
            continue
        c = line[i]
        if line.startswith("//", i):
            break
        if line.startswith("/*", i):
            state["block"] = True
            i += 2
            continue
        if c == '"':
            i += 1
            while i < n and line[i] != '"':
                i += 2 if line[i] == "\\" else 1
            i += 1
            continue
        if c == "'" and re.match(r"'(\\.|[^\\'])'", line[i:]):
            i += len(re.match(r"'(\\.|[^\\'])'", line[i:]).group(0))
            continue
        out.append(c)
        i += 1
    return "".join(out)


def functions(path):
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    state = {"block": False}
    clean = [strip(l, state) for l in lines]
    for start, l in enumerate(clean):
        m = FN.match(l)
        if not m:
            continue
        depth = 0
        opened = False
        for end in range(start, len(clean)):
            s = clean[end]
            if not opened and ";" in s and "{" not in s:
                break  # a declaration (trait method without body)
            for ch in s:
                if ch == "{":
                    depth += 1
                    opened = True
                elif ch == "}":
                    depth -= 1
            if opened and depth <= 0:
                yield m.group(7), start + 1, end - start + 1
                break


def main():
    args = sys.argv[1:]
    limit = 100
    if args[:1] == ["--max"]:
        limit = int(args[1])
        args = args[2:]
    roots = [Path(a) for a in (args or ["crates", "python/src"])]
    long = []
    for root in roots:
        for p in sorted(root.rglob("*.rs")):
            if "target" in p.parts:
                continue
            for name, line, length in functions(p):
                if length > limit:
                    long.append((length, f"{p}:{line}", name))
    for length, where, name in sorted(long, reverse=True):
        print(f"{length:5} {where} {name}")
    if long:
        print(f"{len(long)} function(s) over {limit} lines", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
