#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) and runs each for RUNS inputs (default 10^6), starting from
# the kept corpus in tests/fuzz/corpus/<target>. New crashes are written to build-fuzz/artifacts/.
# Usage: scripts/fuzz.sh [RUNS] [TARGET...]
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-1000000}
shift || true
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || targets=(mesh vtp plan recording measurements streaming calibration hl2ss openni2)

need=()
for p in clang libclang-rt-14-dev; do
  [[ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)" == "install ok installed" ]] || need+=("$p")
done
if [[ ${#need[@]} -gt 0 ]]; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j 2 --target "${targets[@]/%/_fuzz}"
mkdir -p build-fuzz/artifacts
for t in "${targets[@]}"; do
  work=build-fuzz/corpus/$t
  mkdir -p "$work"
  extra=()
  # VTK 9.1's XML reader leaks on some malformed files; that leak is VTK's, not ours.
  [[ $t == vtp ]] && extra+=(-detect_leaks=0)
  echo "== $t: $runs runs"
  build-fuzz/tests/fuzz/${t}_fuzz -runs="$runs" -max_len=4096 -print_final_stats=1 "${extra[@]}" \
    -artifact_prefix=build-fuzz/artifacts/ "$work" "tests/fuzz/corpus/$t" 2>&1 \
    | grep -E '^stat::number_of_executed_units|^stat::average_exec_per_sec|ERROR|SUMMARY|Done' || true
done
