#!/bin/sh
# Issue 19: the quick and the default study, a reference build against this one, whole-process
# wall time, on a quiet machine (README "The default study (measured)", 2026-12-25).
#
#   git worktree add /tmp/wt63 63ff057 && (cd /tmp/wt63 && cargo build --release)
#   cargo build --release
#   sh docs/measurements/issue19-against-63ff057.sh /tmp/wt63/target/release target/release /tmp/ab
#
# The quick study runs 3 times each, reference and this build in turn; then the default study
# once each, reference first (about an hour in all). Times go to OUT/times.txt.
set -u
ref=$(cd "$1" && pwd); new=$(cd "$2" && pwd); out=$3
mkdir -p "$out"
run() { # label bin-dir args...
    label=$1; bin=$2; shift 2
    rm -rf "$out/$label"
    s=$(date +%s.%N)
    TTTZ_LOG=info "$bin/orchestrator" run "$@" --out "$out/$label" > "$out/$label.log" 2>&1
    rc=$?
    e=$(date +%s.%N)
    echo "$label rc=$rc $(echo "$e - $s" | bc) s, ended $(date -u +%H:%M) UTC" | tee -a "$out/times.txt"
}
for i in 1 2 3; do
    run "quick-ref$i" "$ref" quick
    run "quick-new$i" "$new" quick
done
run default-ref "$ref"
run default-new "$new"
