#!/usr/bin/env bash
# The llm designer against a real local server, as a user would run it:
# scripts/llm-server (llama-cpp-python's OpenAI-compatible server, built
# from its sdist, serving SmolLM2-135M-Instruct with a 4096-token context on
# loopback), then `corral evolve --llm-preset llama-cpp` for one generation
# of 2 candidates, then `--resume`. Kept out of .ci/run: the first set-up
# builds llama.cpp, far past the 5 minutes CI may spend on it.
# Checks what the issue asks and writes results/llm-local.md:
#   - every prompt fits the server's context (the server's own token count);
#   - the replies go through the repair loop and end as recorded candidates
#     (a generation where none trains ends with that error, as a run does);
#   - the ledger counts the tokens; a resume asks nothing again;
#   - prompt tokens per kind of prompt, seconds per reply, and the prefix
#     the server reused from the request before (its prompt cache).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -p corral-evolve
bin=target/release/corral
eval "$(scripts/llm-server start | sed 's/^/export /')"
trap 'scripts/llm-server stop' EXIT
out=target/bench/llm-local
rm -rf "$out"
mkdir -p "$out" results
printf 'max_repairs = 1\nreview = "off"\n[train]\nenv_steps = 2000\n[train.mappo]\nenvs = 8\n' >"$out/evolve.toml"
log=${LLM_HOME:-${TMPDIR:-/tmp}/corral-llm}/server.log
# A generation of which no candidate trains ends with that error, every
# candidate recorded; anything else is a failure of the run.
finish() {
  local status=0
  "$@" >"$out/last.json" 2>"$out/last.err" || status=$?
  [ "$status" -eq 0 ] || grep -q "no candidate could be trained" "$out/last.err" || {
    cat "$out/last.err" >&2
    exit 1
  }
}
start=$(date +%s)
finish "$bin" evolve --llm-preset llama-cpp --llm-url "$LLM_URL" --llm-timeout 900 \
  --generations 1 --candidates 2 --trials 20 --seed 1 --config "$out/evolve.toml" \
  --out "$out/run" --json
echo "$(( $(date +%s) - start ))" >"$out/seconds"
cp "$out/run/ledger.json" "$out/ledger-run.json"
cp "$log" "$out/server.log"
finish "$bin" evolve --resume "$out/run" --json
cp "$out/run/ledger.json" "$out/ledger-resumed.json"
python3 bench/llm_local_table.py "$out" "$(git rev-parse --short HEAD)" "${LLM_THREADS:-$(nproc)}" \
  | tee results/llm-local.md
