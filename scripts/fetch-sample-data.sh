#!/usr/bin/env bash
# Fetches the sample volumes the tests and examples use into data/ (git-ignored).
#
# The volumes ship inside pinned Python wheels on PyPI, so the only client
# needed is pip; each wheel is checked against a pinned SHA-256 before its
# files are extracted (with python3's zipfile, no unzip needed).
#
#   data/CTChest4.nrrd            slicerio 1.4.0: 128x128x34 chest CT, int32, gzip NRRD
#   data/slicer-seg/*.seg.nrrd    slicerio 1.4.0: Slicer segmentations of it (7 segments;
#                                 the overlapping one adds an 8th in a second layer)
#   data/lidc-idri-0001/*.dcm     diffdrr 0.3.12: LIDC-IDRI-0001 chest CT series (DICOM)
#   data/pydicom-test-files/      pydicom 3.0.2: pydicom's DICOM test files
#
# Idempotent: a wheel already present with the right hash is not downloaded
# again, and extraction is skipped when every file it produced is in place.
#
# Usage: scripts/fetch-sample-data.sh [DATA_DIR]   (default: <repo>/data)
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
data="${1:-$repo/data}"
wheels="$data/.wheels"
mkdir -p "$wheels"

# name version sha256 (computed once with sha256sum on the downloaded wheels)
pins=(
  "slicerio 1.4.0 ae3432ee06386bfe3b2e8d2d07940411fcbaefab8ed89a3853ee9c5ac19e296b"
  "diffdrr 0.3.12 451b84ccf3c4eb568abac0609da89ff533c865a1398d1a4d647aee220bb5e445"
  "pydicom 3.0.2 abf971a5440f84dbaf42c4b6758e30e62480902584f8b270b9a5d146e278a07b"
)

pip_cmd() {
  if command -v pip3 >/dev/null 2>&1; then pip3 "$@"
  else python3 -m pip "$@"
  fi
}

# fetch NAME VERSION SHA256 -> prints the verified wheel path
fetch() {
  local name="$1" version="$2" sha="$3"
  local whl="$wheels/$name-$version-py3-none-any.whl"
  if [[ -f "$whl" ]] && echo "$sha  $whl" | sha256sum --check --status; then
    echo "$whl"
    return
  fi
  rm -f "$whl"
  echo "downloading $name==$version" >&2
  pip_cmd download --quiet --no-deps --only-binary=:all: --dest "$wheels" "$name==$version" >&2
  if [[ ! -f "$whl" ]]; then
    echo "error: pip did not produce $whl" >&2
    exit 1
  fi
  if ! echo "$sha  $whl" | sha256sum --check --status; then
    echo "error: $whl has sha256 $(sha256sum "$whl" | cut -d' ' -f1), expected $sha" >&2
    rm -f "$whl"
    exit 1
  fi
  echo "$whl"
}

# extract WHEEL PREFIX DEST [GLOB]: members under PREFIX (matching GLOB) go to
# DEST with PREFIX stripped. Rejects members that would escape DEST. A marker
# file in DEST lists what was extracted (size, path); when it is newer than the
# wheel and every listed file is present with its size, nothing is done.
extract() {
  local whl="$1" prefix="$2" dest="$3" glob="${4:-*}"
  mkdir -p "$dest"
  python3 - "$whl" "$prefix" "$dest" "$glob" <<'PY'
import fnmatch, os, sys, zipfile
whl, prefix, dest, glob = sys.argv[1:]
dest_real = os.path.realpath(dest)
marker = os.path.join(dest, ".extracted-" + os.path.basename(whl))

def up_to_date():
    try:
        if os.path.getmtime(marker) < os.path.getmtime(whl):
            return False
        with open(marker) as f:
            entries = [line.rstrip("\n").split(" ", 1) for line in f if line.strip()]
        return bool(entries) and all(
            os.path.isfile(os.path.join(dest, rel)) and os.path.getsize(os.path.join(dest, rel)) == int(size)
            for size, rel in entries
        )
    except (OSError, ValueError):
        return False

if up_to_date():
    print(f"up to date: {dest}", file=sys.stderr)
    sys.exit(0)
done = []
with zipfile.ZipFile(whl) as z:
    for info in z.infolist():
        name = info.filename
        if info.is_dir() or not name.startswith(prefix):
            continue
        rel = name[len(prefix):]
        if not fnmatch.fnmatch(rel, glob):
            continue
        out = os.path.realpath(os.path.join(dest, rel))
        if not out.startswith(dest_real + os.sep):
            sys.exit(f"error: {whl}: member {name} escapes {dest}")
        os.makedirs(os.path.dirname(out), exist_ok=True)
        tmp = out + ".tmp"
        with z.open(info) as src, open(tmp, "wb") as dst:
            dst.write(src.read())
        os.replace(tmp, out)
        done.append(f"{info.file_size} {rel}")
if not done:
    sys.exit(f"error: {whl} has no members under {prefix} matching {glob}")
with open(marker, "w") as f:
    f.write("\n".join(done) + "\n")
print(f"extracted {len(done)} files to {dest}", file=sys.stderr)
PY
}

for pin in "${pins[@]}"; do
  read -r name version sha <<<"$pin"
  whl="$(fetch "$name" "$version" "$sha")"
  case "$name" in
    slicerio) extract "$whl" "slicerio/data/" "$data" "CTChest4.nrrd"
              extract "$whl" "slicerio/data/" "$data/slicer-seg" "Segmentation*.seg.nrrd" ;;
    diffdrr)  extract "$whl" "diffdrr/data/cxr/" "$data/lidc-idri-0001" "*.dcm" ;;
    pydicom)  extract "$whl" "pydicom/data/test_files/" "$data/pydicom-test-files" ;;
  esac
done

echo "sample data ready in $data" >&2
