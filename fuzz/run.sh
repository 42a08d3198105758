#!/usr/bin/env bash
# Fuzzes brickcast-io's parsers: each target for SECONDS (default 20), one
# after the other, with the memory limits every loader must respect.
#
#   fuzz/run.sh [SECONDS] [TARGET...]     targets: nrrd nifti metaimage dicom_series raw vti zarr
#   fuzz/run.sh --check [TARGET...]       only replay the checked-in corpus
#
# A target fails on a panic, a hang (-timeout), a single allocation over
# 512 MiB (-malloc_limit_mb) or more than 1 GiB resident (-rss_limit_mb).
# Each run starts from fuzz/corpus/<target>/ (seeds from make-corpus.py and
# past crashers, read only); what the run discovers goes to a scratch corpus
# (FUZZ_WORK_DIR/<target> if that is set, so long local runs can resume,
# else a temporary folder removed at the end). Crashing inputs land in
# fuzz/artifacts/<target>/; reproduce one with
#   cargo +nightly fuzz run <target> fuzz/artifacts/<target>/<file>
# and, once fixed, copy it to fuzz/corpus/<target>/ (see fuzz/README.md).
#
# Needs a nightly toolchain (installed with rustup if missing) and
# cargo-fuzz (installed with `cargo install --locked` if missing).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

ALL_TARGETS=(nrrd nifti metaimage dicom_series raw vti zarr)
secs=20
check_only=0
if [[ "${1:-}" == "--check" ]]; then
  check_only=1
  shift
elif [[ "${1:-}" =~ ^[0-9]+$ ]]; then
  secs=$1
  shift
fi
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || targets=("${ALL_TARGETS[@]}")

if ! rustup run nightly rustc --version >/dev/null 2>&1; then
  rustup toolchain install nightly --profile minimal
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked
fi

scratch=$(mktemp -d "$( [[ -d /dev/shm && -w /dev/shm ]] && echo /dev/shm || echo "${TMPDIR:-/tmp}")/brickcast-fuzz.XXXXXX")
trap 'rm -rf "$scratch"' EXIT
# The targets write their input files here (brickcast_fuzz::scratch).
export BRICKCAST_FUZZ_TMP="$scratch/files"
mkdir -p "$BRICKCAST_FUZZ_TMP"
# One rayon worker: frugal on shared machines, and runs are reproducible.
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}

# Release build with debug assertions, overflow checks and AddressSanitizer
# (cargo-fuzz's defaults; the sanitizer is what makes -malloc_limit_mb work).
if [[ ${#targets[@]} -eq 1 ]]; then
  cargo +nightly fuzz build "${targets[0]}"
else
  cargo +nightly fuzz build
fi

limits=(-rss_limit_mb=1024 -malloc_limit_mb=512 -timeout=10 -max_len=8192)
failed=()
for t in "${targets[@]}"; do
  log="$scratch/$t.log"
  args=("${limits[@]}" -print_final_stats=1)
  [[ -f "fuzz/dict/$t.dict" ]] && args+=("-dict=fuzz/dict/$t.dict")
  if (( check_only )); then
    # -runs=0: execute every corpus input once, mutate nothing.
    corpora=("fuzz/corpus/$t")
    args+=(-runs=0)
  else
    work="${FUZZ_WORK_DIR:-$scratch/corpus}/$t"
    mkdir -p "$work"
    corpora=("$work" "fuzz/corpus/$t")
    args+=("-max_total_time=$secs")
  fi
  start=$(date +%s)
  if cargo +nightly fuzz run "$t" "${corpora[@]}" -- "${args[@]}" >"$log" 2>&1; then
    stats=$(grep -E '^stat::(number_of_executed_units|peak_rss_mb)' "$log" | sed 's/^stat:://' | tr '\n' ' ' | tr -s ' ' || true)
    cov=$(grep -oE 'cov: [0-9]+ ft: [0-9]+ corp: [0-9]+/[0-9]+[a-zA-Z]*' "$log" | tail -1 || true)
    echo "fuzz $t: ok in $(( $(date +%s) - start )) s; ${stats}${cov}"
  else
    echo "fuzz $t: FAILED after $(( $(date +%s) - start )) s:"
    # The panic message or sanitizer/libFuzzer error, and where the input went.
    grep -E -A3 'panicked at|^==[0-9]+== ?ERROR|^SUMMARY|Test unit written|^error' "$log" | grep -v '^    #' | head -n 40 || tail -n 40 "$log"
    failed+=("$t")
  fi
done

if [[ ${#failed[@]} -gt 0 ]]; then
  echo "fuzz: failures in ${failed[*]} (inputs in fuzz/artifacts/<target>/)"
  exit 1
fi
