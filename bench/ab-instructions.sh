#!/usr/bin/env bash
# Instruction-count A/B of two brickcast binaries (valgrind cachegrind, no
# cache simulation): deterministic for the same binary and input, so it
# compares builds on a loaded machine where wall time cannot.
#   bench/ab-instructions.sh OLD_BINARY NEW_BINARY [OUT_DIR]
# Prints "preset level binary instructions" lines. PRESETS lists the
# presets as NEW[:OLD] when the old binary knew a preset by another name
# (e.g. PRESETS="bone:ct-bone soft-tissue:ct-soft-tissue" against binaries
# before the 2026-12-19 rename).
set -euo pipefail
old=$1; new=$2; out=${3:-target/ab-instructions}
mkdir -p "$out"
vol="$out/ph128.nrrd"
[ -s "$vol" ] || "$new" phantom --size 128,128,128 -o "$vol" >/dev/null
for pair in ${PRESETS:-bone soft-tissue}; do
  preset=${pair%%:*}; old_name=${pair#*:}
  for isa in avx2 portable scalar; do
    for which in old new; do
      bin=$old; name=$old_name
      [ "$which" = new ] && { bin=$new; name=$preset; }
      valgrind --tool=cachegrind --cache-sim=no --cachegrind-out-file="$out/$which-$isa-$preset.out" \
        "$bin" bench "$vol" --preset "$name" --frames 4 --size 256x256 --isa "$isa" --threads 1 --smt 1 --json \
        >"$out/$which-$isa-$preset.json" 2>"$out/$which-$isa-$preset.err"
      echo "$preset $isa $which $(awk '/^summary:/ {print $2}' "$out/$which-$isa-$preset.out")"
    done
  done
done
