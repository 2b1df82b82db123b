#!/usr/bin/env bash
# Run the cargo-fuzz targets in fuzz/ for a given time.
#
#   scripts/fuzz.sh TARGET SECONDS     one target (mcap_read, table_read,
#                                      plant_parse, json_flatten)
#   scripts/fuzz.sh all SECONDS        each target in turn, SECONDS each
#
# One libFuzzer process at a time (one job, one worker: libFuzzer's default
# when -jobs/-workers are not given). New inputs go to fuzz/corpus/TARGET
# (git-ignored); the committed seeds in fuzz/seeds/TARGET are read as well.
# Crashes land in fuzz/artifacts/TARGET, the libFuzzer log in
# fuzz/logs/TARGET-<time>.log. Needs a nightly toolchain and cargo-fuzz
# (`cargo install cargo-fuzz --locked`).
#
# Environment: FUZZ_SANITIZER (default none: the ASan build of polars and
# rerun is very slow; `address` works too), FUZZ_MAX_LEN (default 65536),
# FUZZ_RSS_MB (default 2048), FUZZ_TIMEOUT (seconds per input, default 30),
# FUZZ_NO_BUILD=1 (run the binaries already in fuzz/target as they are: for a
# long run while the crate is being edited, so that each target does not
# rebuild against half-finished sources).
set -euo pipefail

cd "$(dirname "$0")/.."
ROOT=$PWD
TARGETS=(mcap_read table_read plant_parse json_flatten)

usage() { echo "usage: $0 {$(IFS='|'; echo "${TARGETS[*]}")|all} SECONDS" >&2; exit 2; }
[[ $# -eq 2 && $2 =~ ^[0-9]+$ ]] || usage

SAN=${FUZZ_SANITIZER:-none}
MAX_LEN=${FUZZ_MAX_LEN:-65536}
RSS=${FUZZ_RSS_MB:-2048}
TIMEOUT=${FUZZ_TIMEOUT:-30}
# cargo-fuzz builds into fuzz/target; a CARGO_TARGET_DIR would move it.
unset CARGO_TARGET_DIR
# The machine is shared: polars and rayon on one thread each.
export POLARS_MAX_THREADS=1 RAYON_NUM_THREADS=1

run_one() {
    local t=$1 secs=$2
    local corpus="$ROOT/fuzz/corpus/$t" seeds="$ROOT/fuzz/seeds/$t"
    mkdir -p "$corpus" "$ROOT/fuzz/logs" "$ROOT/fuzz/artifacts/$t"
    local log
    log="$ROOT/fuzz/logs/$t-$(date -u +%Y%m%dT%H%M%SZ).log"
    local dirs=("$corpus")
    [[ -d $seeds ]] && dirs+=("$seeds")
    echo "== $t: ${secs}s, sanitizer $SAN, max_len $MAX_LEN, rss limit ${RSS} MB; log $log"
    local rc=0
    local run=(cargo +nightly fuzz run -s "$SAN" "$t" "${dirs[@]}" --)
    if [[ ${FUZZ_NO_BUILD:-0} == 1 ]]; then
        run=("$ROOT/fuzz/target/x86_64-unknown-linux-gnu/release/$t" -artifact_prefix="$ROOT/fuzz/artifacts/$t/" "${dirs[@]}")
    fi
    (cd "$ROOT/fuzz" && "${run[@]}" \
        -max_total_time="$secs" -rss_limit_mb="$RSS" -malloc_limit_mb="$RSS" -max_len="$MAX_LEN" \
        -timeout="$TIMEOUT" -print_final_stats=1) >"$log" 2>&1 || rc=$?
    local execs files bytes
    execs=$(grep -oE 'stat::number_of_executed_units: [0-9]+' "$log" | tail -1 | awk '{print $2}')
    files=$(find "$corpus" -type f | wc -l)
    bytes=$(du -sb "$corpus" | cut -f1)
    echo "   $(grep -E '^#[0-9]+.*(DONE|NEW|REDUCE|pulse)' "$log" | tail -1)"
    echo "   execs ${execs:-?}, corpus $files files ($bytes bytes), exit $rc"
    if [[ $rc -ne 0 ]]; then
        grep -E 'panicked at|ERROR: libFuzzer|SUMMARY|Test unit written' "$log" | head -5 | sed 's/^/   /'
    fi
    return $rc
}

if [[ $1 == all ]]; then
    failed=0
    for t in "${TARGETS[@]}"; do run_one "$t" "$2" || failed=1; done
    exit $failed
fi
[[ " ${TARGETS[*]} " == *" $1 "* ]] || usage
run_one "$1" "$2"
