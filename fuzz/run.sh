#!/usr/bin/env bash
# Fuzz every target for SECONDS seconds each (default 60); fail on any crash.
#
#   fuzz/run.sh 60                 # qp_bytes, qp_text, walking
#   fuzz/run.sh 60 walking         # only the named targets
#
# Installs cargo-fuzz if it is missing, builds the targets with nightly
# (`--features fuzzing` turns the libFuzzer binaries on), runs each on a
# scratch copy of its seed corpus (fuzz/corpus/<target>, committed seeds
# are not rewritten) with crashes going to fuzz/artifacts/<target>/. libFuzzer
# runs in fork mode and keeps going after a crash, so one run reports every
# crash it finds; the script exits 1 if any target crashed. Replay a crash
# on stable with `cargo test -p qp-fuzz` (it replays fuzz/artifacts/ too) or
# `cargo run -p qp-fuzz --example show -- TARGET FILE`.
set -euo pipefail
SECONDS_PER_TARGET="${1:-60}"
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
cd "$root"

if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked
fi
TOOLCHAIN="${FUZZ_TOOLCHAIN:-nightly}"
export CARGO_TARGET_DIR="${FUZZ_TARGET_DIR:-$root/target/fuzz}"
targets=$(grep -A1 '^\[\[bin\]\]' "$here/Cargo.toml" | sed -n 's/^name = "\(.*\)"/\1/p')
if [ "$#" -gt 1 ]; then
    shift
    for t in "$@"; do
        echo "$targets" | grep -qx "$t" || { echo "fuzz: unknown target $t (have: $(echo $targets))" >&2; exit 2; }
    done
    targets="$*"
fi

cargo "+$TOOLCHAIN" fuzz build --fuzz-dir "$here" --features fuzzing

failed=()
for t in $targets; do
    mkdir -p "$here/artifacts/$t" "$here/corpus/$t"
    work="$(mktemp -d)"
    cp -r "$here/corpus/$t/." "$work/" 2>/dev/null || true
    before=$(find "$here/artifacts/$t" -type f | wc -l)
    echo "== $t: ${SECONDS_PER_TARGET}s"
    set +e
    cargo "+$TOOLCHAIN" fuzz run --fuzz-dir "$here" --features fuzzing "$t" "$work" -- \
        -max_total_time="$SECONDS_PER_TARGET" -timeout=10 -rss_limit_mb=2048 \
        -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 \
        -artifact_prefix="$here/artifacts/$t/" -max_len=4096 2>&1 | tee "$work.log" \
        | grep -E '^(#|==|INFO: fuzzed|.*crash-|.*timeout-|.*oom-)' | tail -n 20
    rc=${PIPESTATUS[0]}
    set -e
    after=$(find "$here/artifacts/$t" -type f | wc -l)
    new=$((after - before))
    echo "== $t: exit $rc, $new new artifact(s), corpus $(ls "$work" | wc -l) inputs"
    if [ "$new" -gt 0 ] || [ "$rc" -ne 0 ]; then
        failed+=("$t")
    fi
    rm -rf "$work" "$work.log"
done

if [ "${#failed[@]}" -gt 0 ]; then
    echo "fuzz: crashes in: ${failed[*]} (see fuzz/artifacts/)" >&2
    exit 1
fi
echo "fuzz: no crash in $(echo $targets | wc -w) targets, ${SECONDS_PER_TARGET}s each"
