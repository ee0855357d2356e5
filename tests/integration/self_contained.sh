#!/usr/bin/env bash
# A clone alone has everything the tests and tools read: no code or build file names a path
# outside the checkout (such as ../shared, where the data of data/ once lay), and no path that the
# configured tests (their commands and compile definitions) name lies outside the source and build
# trees. usage: self_contained.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
source=$(cd "$1" && pwd -P) build=$(cd "$2" && pwd -P)
parent=$(dirname "$source")
fail() { echo "self_contained: $1"; exit 1; }

# The tracked code, build files and scripts (docs may tell where data came from).
cd "$source"
found=$(git ls-files -- '*.cpp' '*.hpp' '*.cmake' '*.in' '*.sh' '*.py' 'CMakeLists.txt' '*/CMakeLists.txt' tools .ci |
  sort -u | xargs grep -nE '\.\./shared|/work/shared|PROJECT_SOURCE_DIR\}/\.\.' -- 2>/dev/null | grep -v '^tests/integration/self_contained.sh:' || true)
[ -z "$found" ] || fail "a path outside the checkout: $found"

# Every absolute path the configured tests name, beside the source tree: inside it or the build tree.
outside=$(find "$build" \( -name CTestTestfile.cmake -o -name flags.make \) -print0 | xargs -0 cat |
  grep -oE "$parent/[^ \"';)]+" | sort -u | while read -r path; do
    case $path in "$source"|"$source"/*|"$build"|"$build"/*) ;; *) echo "$path" ;; esac
  done)
[ -z "$outside" ] || fail "the configured tests read outside the checkout: $outside"
echo "self_contained: nothing read outside $source"
