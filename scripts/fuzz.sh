#!/usr/bin/env bash
# The ifpc_tick fuzzer (tests/fuzz/fuzz_tick.c) by hand; tests/fuzz/README.md. Flags as tests/fuzz/test_fuzz_tick.py.
#
#   scripts/fuzz.sh build <folder> [-DNAME=VALUE ...]       builds build/fuzz/<folder>/fuzz_tick and prints its path
#   scripts/fuzz.sh run <folder> [seconds] [libFuzzer options ...]
#       fuzzes for `seconds` (default 60) over build/fuzz/<folder>/corpus, a working copy of
#       tests/fuzz/corpus/<folder> (made on the first run, then kept and grown: the committed corpus is not touched);
#       crash inputs go to build/fuzz/<folder>/artifacts/
#
# <folder> is a generated folder name (hrp2_sagittal, talos_rf). CC overrides the compiler (clang by default).
# FUZZ_CFLAGS adds compile flags to every build, e.g. FUZZ_CFLAGS=-DFUZZ_SELFTEST=3 (fuzz_tick.c).
set -euo pipefail
cd "$(dirname "$0")/.."
CC="${CC:-clang}"
SAN=(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
CFLAGS=(-std=c99 -g -O1 "${SAN[@]}")

usage() { sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }

build() {
    local m="$1"; shift
    [ -f "generated/$m/include/$m.h" ] || { echo "no generated folder generated/$m" >&2; exit 2; }
    local out="build/fuzz/$m" mf=(-DIFPC_PREFIX="$m" -DIFPC_PREFIX_UC="${m^^}" -I"generated/$m/include" -Iruntime/c)
    mkdir -p "$out"
    # the generated terms once (large, straight-line): rebuilt only when the source is newer
    if [ ! -f "$out/terms.o" ] || [ "generated/$m/src/${m}_terms.c" -nt "$out/terms.o" ]; then
        "$CC" "${CFLAGS[@]}" -fsanitize=fuzzer-no-link "${mf[@]}" -c "generated/$m/src/${m}_terms.c" -o "$out/terms.o"
    fi
    # shellcheck disable=SC2086
    "$CC" -Wall -Wextra -Werror -pedantic "${CFLAGS[@]}" -fsanitize=fuzzer "${mf[@]}" ${FUZZ_CFLAGS:-} "$@" \
        tests/fuzz/fuzz_tick.c runtime/c/ifpc.c runtime/c/ifpc_linalg.c "$out/terms.o" -lm -o "$out/fuzz_tick"
    echo "$out/fuzz_tick"
}

[ $# -ge 2 ] || usage
cmd="$1" m="$2"; shift 2
case "$cmd" in
build) build "$m" "$@" ;;
run)
    secs="${1:-60}"; [ $# -gt 0 ] && shift
    exe="$(build "$m")"
    out="build/fuzz/$m"
    [ -d "$out/corpus" ] || cp -r "tests/fuzz/corpus/$m" "$out/corpus"
    mkdir -p "$out/artifacts"
    exec "$exe" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1 \
        -artifact_prefix="$out/artifacts/" "$@" "$out/corpus"
    ;;
*) usage ;;
esac
