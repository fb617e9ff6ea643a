#!/usr/bin/env bash
# Runs the fuzz targets one after another, each for SECONDS (default 20) from its seed
# corpus: `fuzz/run.sh [SECONDS] [TARGET...]` (every target by default). What CI runs.
# FUZZ_SEED=N fixes libFuzzer's seed (CI uses 1, so that a run explores what the last
# one did and a failure is one a rerun shows); unset or 0, each run draws its own.
#
# New inputs go to a scratch corpus, so fuzz/corpus/ stays the seeds. A panic or abort,
# a hang (an input taking over 10 s) or running out of memory (over 2 GiB) makes
# libFuzzer write the input to fuzz/artifacts/<target>/; the script then goes on with
# the other targets and fails at the end. Minimise such an input (`cargo fuzz tmin`,
# below), fix the loader and add the input to tests/data/fuzz/<target>/, which
# tests/fuzz_regressions.rs replays.
#
# Needs cargo-fuzz (`cargo install cargo-fuzz --locked`). It passes nightly-only flags
# to rustc; RUSTC_BOOTSTRAP=1 lets a stable toolchain take them. No sanitizer: the
# loaders are safe Rust, so what there is to find is panics, aborts, hangs and OOMs;
# overflow checks and debug assertions are on.
set -euo pipefail
cd "$(dirname "$0")"
seconds=${1:-20}
shift || true
export RUSTC_BOOTSTRAP=1
# Optimised, with overflow checks and debug assertions; 16 codegen units build in half
# the time of cargo-fuzz's default of 1 (what a short run spends most on).
build=(-O -a -s none --codegen-units 16)
if [ $# -gt 0 ]; then
    targets=("$@")
else
    mapfile -t targets < <(cargo fuzz list)
fi
cargo fuzz build "${build[@]}"
work=$(mktemp -d)
# The targets write each input to a scratch file ($TMPDIR/facade-fuzz-<pid>/): in
# memory where /dev/shm is there, so that the disk is not what bounds their rate.
scratch=$(mktemp -d -p "$([ -w /dev/shm ] && echo /dev/shm || echo "${TMPDIR:-/tmp}")")
trap 'rm -rf "$work" "$scratch"' EXIT
failed=()
for t in "${targets[@]}"; do
    mkdir -p "$work/$t"
    log="$work/$t.log"
    # A target's dictionary (its file format's keywords), if it has one.
    dict=()
    [ -f "dicts/$t.dict" ] && dict=(-dict="$PWD/dicts/$t.dict")
    start=$(date +%s)
    if TMPDIR="$scratch" cargo fuzz run "${build[@]}" "$t" "$work/$t" "$PWD/corpus/$t" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
        -seed="${FUZZ_SEED:-0}" \
        "${dict[@]}" >"$log" 2>&1; then
        runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")
        echo "fuzz $t: no crash in ${runs:-?} runs ($(($(date +%s) - start)) s)"
    else
        tail -n 60 "$log"
        echo "fuzz $t: FAILED; the input is in fuzz/artifacts/$t/. Minimise it with"
        echo "  RUSTC_BOOTSTRAP=1 cargo fuzz tmin ${build[*]} $t fuzz/artifacts/$t/FILE"
        echo "then fix the loader and add the input to tests/data/fuzz/$t/."
        failed+=("$t")
    fi
done
if [ ${#failed[@]} -gt 0 ]; then
    echo "fuzz targets that failed: ${failed[*]}"
    exit 1
fi
