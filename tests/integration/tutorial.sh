#!/usr/bin/env bash
# Runs docs/plugins.md's tutorial as a reader would: installs rle from the build into a scratch
# prefix (the tutorial's RLE_PREFIX), writes every file the tutorial shows, and runs its ```sh
# blocks in order in one shell from a clean directory (```sh checkout blocks from a checkout whose
# build/ is this build). The tutorial fails if any command does.
set -euo pipefail
build_dir=$1 source_dir=$2
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
doc="$source_dir/docs/plugins.md"
mkdir "$scratch/checkout" "$scratch/work"
ln -s "$(cd "$build_dir" && pwd)" "$scratch/checkout/build"

# Each fenced block: ```LANG FILE writes FILE under work/; ```sh [checkout] adds its lines to the
# script, after a cd to where they run.
script="$scratch/tutorial.sh"
files=0 blocks=0
{
  echo "set -euxo pipefail"
  block="" target="" fence='^```([a-z]+) *(.*)$'
  while IFS= read -r line; do
    if [ -z "$block" ]; then
      [[ $line =~ $fence ]] || continue
      block=${BASH_REMATCH[1]} target=${BASH_REMATCH[2]}
      if [ "$block" = sh ]; then
        [ "$target" = checkout ] && echo "cd '$scratch/checkout'" || echo "cd '$scratch/work'"
        blocks=$((blocks + 1))
      elif [ -n "$target" ]; then
        mkdir -p "$(dirname "$scratch/work/$target")"
        : > "$scratch/work/$target"
        files=$((files + 1))
      fi
    elif [ "$line" = '```' ]; then
      block="" target=""
    elif [ "$block" = sh ]; then
      echo "$line"
    elif [ -n "$target" ]; then
      echo "$line" >> "$scratch/work/$target"
    fi
  done < "$doc"
} > "$script"
((files && blocks)) || { echo "tutorial: no files or no commands found in $doc" >&2; exit 1; }

RLE_PREFIX="$scratch/prefix" HOME="$scratch/home" bash "$script" > "$scratch/tutorial.log" 2>&1 || {
  cat "$scratch/tutorial.log" >&2
  echo "tutorial: a command of $doc failed (above)" >&2
  exit 1
}
grep -q "rle_reach.so" "$scratch/work/runs/reach/seed_1/summary.json"
echo "the tutorial of docs/plugins.md runs from a clean directory: ok"
