#!/usr/bin/env bash
# The fuzzing campaign (issue 23), outside CI: every target for at least
# GOAL seconds of CPU (default one hour), in slices of SLICE seconds (default
# 900, and no longer than what a target still lacks) taken most-behind
# first, JOBS at a time (default 1). Resumable, on this
# machine or a fresh clone: every slice appends a line to
# results/fuzz/campaign.tsv, whose sums say what is left, and merges what
# it found into the corpus kept in results/fuzz/corpus/<target>/,
# which is committed and which the next slice starts from. Builds the
# committed tree (a dirty one is refused) and keeps its binaries by the last
# commit that changed the fuzzed code, which the ledger names; crashes go
# to target/fuzz-campaign/crashes/ for fuzz/regressions/ and a test.
# UNTIL (anything `date -d` reads, say 14:15) ends the campaign by then:
# slices are cut short to end by it, and none starts after it.
# TARGETS (a list, say TARGETS=recording) fuzzes only those: to soak a
# target again after fixing what it found, give it a higher GOAL.
# Usage: [TARGETS=...] bench/fuzz-campaign.sh [GOAL] [SLICE] [JOBS] [UNTIL]
set -euo pipefail
cd "$(dirname "$0")/.."
goal=${1:-3600} slice=${2:-900} jobs=${3:-1}
until_s=$(date -d "${4:-9999-12-31}" +%s) ||
  { echo "fuzz-campaign: UNTIL '${4:-}' is not a date"; exit 1; }
[ -z "$(git status --porcelain -- core trainer evolve-cli fuzz)" ] ||
  { echo "fuzz-campaign: commit the tree first (the ledger names the commit)"; exit 1; }
# The code fuzzed: the crates, the targets and the lockfiles.
# Seven hex digits whatever git's own abbreviation, so the ledger's agree.
commit=$(git log -1 --format=%H -- core trainer evolve-cli fuzz Cargo.lock | cut -c1-7)
camp=target/fuzz-campaign
scripts/fuzz-tools
bin=$camp/bin-$commit
if [ ! -d "$bin" ]; then
  cargo +nightly fuzz build --sanitizer none --release
  mkdir -p "$bin.tmp"
  for t in $(cargo +nightly fuzz list); do
    cp "fuzz/target/x86_64-unknown-linux-gnu/release/$t" "$bin.tmp/"
  done
  mv "$bin.tmp" "$bin"
fi
rustc=$(rustc +nightly --version | cut -d' ' -f2-3)
ledger=results/fuzz/campaign.tsv
[ -f "$ledger" ] || printf 'utc\tcommit\trustc\ttarget\twall_s\tcpu_s\texecutions\tcov\tft\tcorpus\tcrashes\n' > "$ledger"
mkdir -p "$camp/logs" "$camp/crashes"
# CPU seconds so far per target, from the ledger.
done_s() { awk -F'\t' -v t="$1" 'NR > 1 && $4 == t { s += $6 } END { printf "%d", s }' "$ledger"; }

one_slice() {
  local t=$1 corpus=$camp/corpus/$1 kept=results/fuzz/corpus/$1
  # A last slice only as long as the target lacks (plus a little: CPU time
  # runs a few seconds behind the wall-clock limit), so a campaign ends near
  # GOAL rather than up to a slice past it.
  local lacking=$(( goal - $(done_s "$1") + 10 ))
  local left=$(( until_s - $(date +%s) ))
  local length=$(( lacking < slice ? lacking : slice ))
  length=$(( left < length ? left : length ))
  local log=$camp/logs/$1-$(date -u +%Y%m%dT%H%M%S).log
  mkdir -p "$corpus"
  if [ -z "$(ls -A "$corpus")" ]; then
    if [ -d "$kept" ]; then cp "$kept"/* "$corpus/"; else cp fuzz/seeds/"$t"/* "$corpus/"; fi
  fi
  local extra=() dict=() before after user sys
  [ -d fuzz/regressions/"$t" ] && extra=(fuzz/regressions/"$t")
  [ -f fuzz/dict/"$t".dict ] && dict=(-dict=fuzz/dict/"$t".dict)
  before=$(ls "$camp/crashes" | grep -c "^$t-" || true)
  # A crash ends the slice early; its input is kept and the next slice goes on.
  local TIMEFORMAT='%R %U %S'
  { time "$bin/$t" -max_total_time="$length" -timeout=10 -rss_limit_mb=4096 -print_final_stats=1 \
    "${dict[@]}" -artifact_prefix="$camp/crashes/$t-" "$corpus" "${extra[@]}" > "$log" 2>&1 ||
    true; } 2> "$log.time"
  local wall cpu
  read -r wall user sys < "$log.time"
  cpu=$(awk -v u="$user" -v s="$sys" 'BEGIN { printf "%.0f", u + s }')
  after=$(ls "$camp/crashes" | grep -c "^$t-" || true)
  local last execs
  last=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$(date -u +%FT%TZ)" "$commit" "$rustc" "$t" \
    "${wall%.*}" "$cpu" "$execs" \
    "$(grep -o 'cov: [0-9]*' <<<"$last" | grep -o '[0-9]*' || echo 0)" \
    "$(grep -o 'ft: [0-9]*' <<<"$last" | grep -o '[0-9]*' || echo 0)" \
    "$(ls "$corpus" | wc -l)" "$(( after - before ))" >> "$ledger"
  # Add to the kept corpus only the inputs that bring features it lacks
  # (named by hash), so the committed files change little from slice to slice.
  mkdir -p "$kept"
  "$bin/$t" -merge=1 -timeout=10 -rss_limit_mb=4096 "$kept" "$corpus" > "$log.merge" 2>&1 || true
}

all=$(cargo +nightly fuzz list | tr '\n' ' ')
targets=${TARGETS:-$all}
for t in $targets; do
  [[ " $all " == *" $t "* ]] || { echo "fuzz-campaign: TARGETS names '$t', not one of: $all"; exit 1; }
done
# A running slice's target holds a file with its process id, so neither this
# campaign nor another one on the tree fuzzes that corpus twice at once.
running=$camp/running
mkdir -p "$running"
busy() { [ -f "$running/$1" ] && kill -0 "$(cat "$running/$1")" 2>/dev/null; }
# The target most behind of those short of the goal and not running, so a
# restarted campaign goes on where it is most behind.
next() {
  for t in $targets; do echo "$(done_s "$t") $t"; done | sort -n |
    while read -r s t; do
      if [ "$s" -lt "$goal" ] && ! busy "$t"; then echo "$t"; break; fi
    done
}
while :; do
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
  t=$(next)
  # Past UNTIL (or too close for a slice worth its start-up): start nothing more.
  [ $(( until_s - $(date +%s) )) -ge 30 ] || t=
  if [ -z "$t" ]; then
    # Nothing to start: wait for a running slice, or stop when none is left.
    [ "$(jobs -rp | wc -l)" -gt 0 ] || break
    wait -n || true
    continue
  fi
  { one_slice "$t"; rm -f "$running/$t"; } &
  echo $! > "$running/$t"
done
for t in $targets; do
  [ "$(done_s "$t")" -ge "$goal" ] || { echo "fuzz-campaign: stopped with $t short of $goal s (UNTIL passed, or another campaign has it)"; exit 0; }
done
echo "fuzz-campaign: $(echo $targets | wc -w) targets, each with $goal s; ledger in $ledger"
