#!/usr/bin/env bash
# Developer build outside pip: the extension lands in python/voxmocap/, the C++ benchmark
# and C++ tests in build/dev/. Then: PYTHONPATH=python python -m pytest
set -euo pipefail
cd "$(dirname "$0")/.."
site=$(python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
cmake -S . -B build/dev -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$site" -DVOXMOCAP_BUILD_BENCH=ON -DVOXMOCAP_BUILD_TESTS=ON "$@" >/dev/null
cmake --build build/dev -j 2
