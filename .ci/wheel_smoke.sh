#!/usr/bin/env bash
# Wheel smoke test: build the wheel, install it (not editable) into a fresh venv and run
# `drake-ca demo` from a folder outside the checkout, so the committed models must come from
# the installed package data (drake_ca/core/paths.py), not from training/models.
#
#   .ci/wheel_smoke.sh [WORK_DIR]        # default WORK_DIR: a new folder under /tmp
#
# Needs the package index (drake is a large wheel; pip's cache is reused). Exit status 0 when
# the demo ran and reports its two Drake encounters with no collision. tests/test_packaging.py
# runs this script when DRAKE_CA_WHEEL_TEST=1 (CI sets it).
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-$(mktemp -d /tmp/drake-ca-wheel.XXXXXX)}"
mkdir -p "$work"
python="${PYTHON:-python3}"
rm -rf "$work/dist" "$work/venv" "$work/run"
"$python" -m pip wheel --no-deps -q -w "$work/dist" "$repo"
"$python" -m venv "$work/venv"
"$work/venv/bin/pip" install -q "$work"/dist/drake_ca-*.whl
mkdir -p "$work/run"
cd "$work/run"   # not the checkout: nothing can be found relative to it
"$work/venv/bin/drake-ca" demo --out "$work/run/demo" --json > "$work/demo.json"
"$work/venv/bin/python" - "$work/demo.json" <<'PY'
import json, sys
payload = json.load(open(sys.argv[1]))
policy = payload["policy"]
assert "site-packages" in policy, f"policy {policy} is not the installed package data"
rows = payload["encounters"]
assert [r["angle_deg"] for r in rows] == [10.0, 180.0], rows
assert all(r["collided"] is False for r in rows), rows
print(f"wheel smoke test: demo ran from the installed wheel ({policy}), no collision")
PY
