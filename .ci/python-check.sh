#!/usr/bin/env bash
# The Python example against a fresh recording: .ci/python-check.sh PATH/TO/sidewall
#
# Makes (or reuses) a venv at $HOME/.cache/sidewall-venv with examples/requirements.txt
# (reinstalled only when that file changes: its hash is kept in the venv), records a 20-cycle
# and a 300-cycle monolayer run into a temporary directory and runs
# examples/analyze_recording.py --check on each, then checks a reduced layer's trajectory export
# with examples/check_trajectory.py. Exits non-zero on any failure.
set -euo pipefail

if [ $# -ne 1 ]; then
  echo "usage: $0 PATH/TO/sidewall" >&2
  exit 2
fi
bin=$1
if [ ! -x "$bin" ]; then
  echo "$0: $bin is not an executable sidewall binary" >&2
  exit 2
fi
bin=$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")  # absolute, before the cd below
cd "$(dirname "$0")/.."

start=$(date +%s)
venv="$HOME/.cache/sidewall-venv"
req=examples/requirements.txt
python=${PYTHON:-python3}
want=$(sha256sum "$req" | cut -d' ' -f1)
have=$(cat "$venv/requirements.sha256" 2>/dev/null || true)
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "" 2>/dev/null; then
  echo "creating the venv $venv"
  rm -rf "$venv"
  "$python" -m venv "$venv"
  have=
fi
if [ "$want" != "$have" ]; then
  echo "installing $req into $venv"
  rm -f "$venv/requirements.sha256"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
  echo "$want" > "$venv/requirements.sha256"
else
  echo "venv $venv is up to date with $req"
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# A run shorter than the warm-up (no measurement: the script says so and checks the counts) and
# one with a measurement.
for cycles in 20 300; do
  "$bin" run monolayer --cycles "$cycles" --quiet --force --out "$tmp/mono$cycles.rrd" \
    --summary "$tmp/mono$cycles.json"
  MPLBACKEND=Agg "$venv/bin/python" examples/analyze_recording.py \
    "$tmp/mono$cycles.rrd" "$tmp/mono$cycles.json" --plot "$tmp/mono$cycles.png" --check
done
# The benchmark's trajectory export of a reduced layer, read with numpy (allow_pickle=False) and
# its pattern metrics recomputed independently.
"$bin" run layer --set n=1000 --set box_width=12.91 --cycles 6 --no-record --quiet --force \
  --npz "$tmp/layer.npz" --npz-cycles 4 --summary "$tmp/layer.json"
"$venv/bin/python" examples/check_trajectory.py "$tmp/layer.npz" "$tmp/layer.json"
echo "python check took $(( $(date +%s) - start )) s"
