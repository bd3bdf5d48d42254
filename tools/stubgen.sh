#!/usr/bin/env bash
# Regenerate the type stubs of the C++ extension: python/voxmocap/_core.pyi (committed).
# Run after tools/dev-build.sh whenever a binding changes.
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
PYTHONPATH=python pybind11-stubgen voxmocap._core -o "$out" --numpy-array-use-type-var \
  --ignore-all-errors >/dev/null
cp "$out/voxmocap/_core.pyi" python/voxmocap/_core.pyi
touch python/voxmocap/py.typed
ruff format -q python/voxmocap/_core.pyi || true
echo "wrote python/voxmocap/_core.pyi"
