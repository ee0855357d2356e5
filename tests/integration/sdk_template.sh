#!/usr/bin/env bash
# Installs rle into a scratch prefix, builds the SDK's plugin template out of tree against it with
# find_package(rle), and trains on it with the installed engine.
set -euo pipefail
build_dir=$1 source_dir=$2
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

cmake --install "$build_dir" --prefix "$scratch/prefix" > "$scratch/install.log"
cmake -S "$scratch/prefix/share/rle/template" -B "$scratch/build" -DCMAKE_PREFIX_PATH="$scratch/prefix" \
  -DCMAKE_BUILD_TYPE=Release > "$scratch/configure.log"
cmake --build "$scratch/build" -j2 > "$scratch/build.log"
test -f "$scratch/build/rle_my_env.so"

engine="$scratch/prefix/bin/engine"
"$engine" plugins --plugin-path "$scratch/build" | grep -q "environment  my_env"
"$engine" plugins --plugin-path "$scratch/build" --describe my_env | grep -q "length = 8"
"$engine" run "$scratch/prefix/share/rle/template/my_env.toml" --plugin-path "$scratch/build" --out "$scratch/runs"
summary="$scratch/runs/my_env/seed_1/summary.json"
grep -q '"env": "Corridor-v0"' "$summary"
grep -q '"total_timesteps": 3000' "$summary"
grep -q "rle_my_env.so" "$summary"
echo "out-of-tree plugin built against the installed SDK and trained: ok"
