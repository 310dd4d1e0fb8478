#!/usr/bin/env bash
# Creates (once) the Python environment with the peer simulators that Corral's
# env-step benchmark is compared against: mpe2 (PettingZoo MPE) and JaxMARL.
# Idempotent: an existing environment with the packages importable is reused.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
venv="$root/target/peer-venv"
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c 'import mpe2, jaxmarl, jax' 2>/dev/null; then
  exit 0
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --upgrade pip
"$venv/bin/pip" install --quiet "mpe2==1.1.1" "jaxmarl==0.2.0" jax
"$venv/bin/python" -c 'import mpe2, jaxmarl, jax; print("peers ready: jax", jax.__version__)'
