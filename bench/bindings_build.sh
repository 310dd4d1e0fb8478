#!/usr/bin/env bash
# Clean release build time of the Python bindings' crate (what
# bindings/install compiles), at REV and at the working tree, each from an
# empty target directory, one after the other; prints the seconds and the
# crates each build compiles. Usage: bench/bindings_build.sh REV
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
rev=${1:?usage: bench/bindings_build.sh REV}
python="$root/target/py-venv/bin/python"
[ -x "$python" ] || "$root/bindings/scripts/venv"
work=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$work/rev" 2>/dev/null || true; rm -rf "$work"' EXIT
git -C "$root" worktree add --detach "$work/rev" "$rev" >/dev/null
for tree in "$work/rev" "$root"; do
  cargo fetch --locked --manifest-path "$tree/bindings/Cargo.toml" >/dev/null 2>&1
  start=$(date +%s.%N)
  CARGO_TARGET_DIR="$work/target-$(basename "$tree")" PYO3_PYTHON="$python" \
    cargo build --release --locked --quiet --manifest-path "$tree/bindings/Cargo.toml"
  end=$(date +%s.%N)
  crates=$(cargo tree --locked -e normal --prefix none --manifest-path "$tree/bindings/Cargo.toml" |
    sed 's/ (.*//' | sort -u | wc -l)
  label=$([ "$tree" = "$root" ] && echo "working tree" || echo "$rev")
  printf '%s: %.0f s, %s crates\n' "$label" "$(echo "$end - $start" | bc)" "$crates"
done
