#!/usr/bin/env bash
# tools/run, a newcomer's first command, builds the engine and every plugin and no test (the tests
# are tools/test's), then runs the engine: here in the already built tree, with --help.
set -euo pipefail
build_dir=$1 source_dir=$2
log=$(mktemp)
trap 'rm -f "$log"' EXIT
RLE_BUILD_DIR="$build_dir" "$source_dir/tools/run" --help > "$log" 2>&1 || { cat "$log"; exit 1; }
fail() { echo "tools/run: $1"; cat "$log"; exit 1; }
grep -q "^usage: engine run" "$log" || fail "did not run the engine"
for target in engine rle_sdk plugins; do  # `plugins` depends on every plugin the tree builds by default
  grep -q "Built target $target\$" "$log" || fail "did not build $target"
done
if grep "Built target" "$log" | grep -Eq "unit_|integration_|parity_|learning_|rle_hostile|rle_wrong_|_x86-64"; then
  fail "built a test"
fi
echo "tools/run builds the engine and the plugins, no test: ok"
