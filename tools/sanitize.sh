#!/usr/bin/env bash
# The test suite under AddressSanitizer + UndefinedBehaviorSanitizer, one command:
#   tools/sanitize.sh [pytest args]
# Builds build/asan (extension in build/asan/python/voxmocap with the Python sources copied
# beside it) and runs pytest with the sanitizer runtimes preloaded into the interpreter.
set -euo pipefail
cd "$(dirname "$0")/.."
site=$(python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
out=build/asan/python
mkdir -p "$out"
rm -rf "$out/voxmocap" && cp -r python/voxmocap "$out/voxmocap" && rm -f "$out"/voxmocap/_core*.so
cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVOXMOCAP_SANITIZE=ON \
  -DCMAKE_PREFIX_PATH="$site" -DVOXMOCAP_DEV_OUTPUT_DIR="$PWD/$out/voxmocap" >/dev/null
cmake --build build/asan -j 2
asan=$(g++ -print-file-name=libasan.so)
ubsan=$(g++ -print-file-name=libubsan.so)
LD_PRELOAD="$asan:$ubsan" ASAN_OPTIONS=detect_leaks=0:abort_on_error=0 \
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 PYTHONPATH="$out" \
  python -m pytest -x -q -p no:cacheprovider "$@"
