#!/usr/bin/env bash
# Builds the board image (release, with the defmt log) for the STM32F407 and checks it against the budget:
# flash (text + data) ≤ 128 KiB, static RAM (data + bss) ≤ 32 KiB.
set -euo pipefail
cd "$(dirname "$0")/.."
target=thumbv7em-none-eabihf
cargo build -p firmware --bin board --release --features defmt --target "$target" --quiet
dir="${CARGO_TARGET_DIR:-target}"
elf="$dir/$target/release/board"
size="$(rustc --print sysroot)/lib/rustlib/$(rustc -vV | sed -n 's/^host: //p')/bin/llvm-size"
[ -x "$size" ] || { echo "check-size: llvm-size not found (rustup component add llvm-tools)" >&2; exit 1; }
"$size" -A "$elf" > "$dir/board-size.txt"
# Sections that occupy flash / RAM (cortex-m-rt layout; .uninit and the stack are not static data).
read -r text data bss < <(awk '
  $1 == ".vector_table" || $1 == ".text" || $1 == ".rodata" { t += $2 }
  $1 == ".data" { d += $2 }
  $1 == ".bss" || $1 == ".uninit" { b += $2 }
  END { print t + 0, d + 0, b + 0 }' "$dir/board-size.txt")
flash=$((text + data))
ram=$((data + bss))
flash_max=$((128 * 1024))
ram_max=$((32 * 1024))
awk -v f="$flash" -v r="$ram" -v fm="$flash_max" -v rm="$ram_max" 'BEGIN {
  printf "board image: flash %d B (%.1f KiB of %d KiB), static RAM %d B (%.1f KiB of %d KiB)\n",
    f, f / 1024, fm / 1024, r, r / 1024, rm / 1024 }'
fail=0
[ "$flash" -le "$flash_max" ] || { echo "check-size: flash over budget" >&2; fail=1; }
[ "$ram" -le "$ram_max" ] || { echo "check-size: static RAM over budget" >&2; fail=1; }
exit $fail
