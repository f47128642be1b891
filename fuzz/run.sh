#!/usr/bin/env bash
# Run each fuzz target for SECONDS (default 600) on one CPU core (CORE, default 1), one after the
# other, with the seed corpora of fuzz/seeds/ and a working corpus under OUT (default
# /tmp/g2tr-fuzz). Logs: OUT/log.txt and OUT/scene.txt; crashes: OUT/crashes/.
set -u
SECONDS_EACH=${1:-600}
CORE=${CORE:-1}
OUT=${OUT:-/tmp/g2tr-fuzz}
HERE=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$OUT/corpus/log" "$OUT/corpus/scene" "$OUT/crashes"
cd "$HERE/.."
for t in log scene; do
  taskset -c "$CORE" python "fuzz/fuzz_$t.py" "$OUT/corpus/$t" "fuzz/seeds/$t" \
    -max_total_time="$SECONDS_EACH" -rss_limit_mb=2048 -max_len=65536 \
    -artifact_prefix="$OUT/crashes/$t-" -print_final_stats=1 > "$OUT/$t.txt" 2>&1
  echo "$t: exit $?" >> "$OUT/summary.txt"
done
