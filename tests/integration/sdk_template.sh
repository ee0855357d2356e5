#!/usr/bin/env bash
# Installs rle into a scratch prefix, builds the SDK's plugin templates (one of each kind) out of
# tree against it with find_package(rle), trains each template's config with the installed engine,
# and runs the template's own CTest tests (engine check on each plugin); with PYTHON 1 (the tree
# builds the Python module), steps the installed module's environments.
#   sdk_template.sh BUILD_DIR SOURCE_DIR PYTHON
set -euo pipefail
build_dir=$1 source_dir=$2 python=$3
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
fail() { echo "sdk_template: $*" >&2; exit 1; }

cmake --install "$build_dir" --prefix "$scratch/prefix" > "$scratch/install.log"
template="$scratch/prefix/share/rle/template"
cmake -S "$template" -B "$scratch/build" -DCMAKE_PREFIX_PATH="$scratch/prefix" \
  -DCMAKE_BUILD_TYPE=Release > "$scratch/configure.log"
cmake --build "$scratch/build" -j2 > "$scratch/build.log"

engine="$scratch/prefix/bin/engine"
plugins() { "$engine" plugins --plugin-path "$scratch/build" "$@"; }
run() { "$engine" run "$template/$1.toml" --plugin-path "$scratch/build" --out "$scratch/${2:-runs}" "${@:3}" > /dev/null; }
declare -A kind=([my_env]=environment [my_network]=network [my_replay]=replay [my_explorer]=explorer)
declare -A env_id=([my_env]=Corridor-v0 [my_network]=CartPole-v1 [my_replay]=CartPole-v1 [my_explorer]=Acrobot-v1)
declare -A key=([my_env]="length = 8" [my_network]="hidden_size = 64" [my_replay]="buffer_size = 100000"
  [my_explorer]="decay_steps = 1000")
for name in my_env my_network my_replay my_explorer; do
  test -f "$scratch/build/rle_$name.so" || fail "rle_$name.so was not built"
  plugins | grep -Eq "^${kind[$name]} +$name " || fail "engine plugins does not list ${kind[$name]} $name"
  plugins --describe "$name" | grep -q "${key[$name]}" || fail "engine plugins --describe $name lacks '${key[$name]}'"
  run "$name"
  summary="$scratch/runs/$name/seed_1/summary.json"
  grep -q "\"env\": \"${env_id[$name]}\"" "$summary" || fail "$name: not trained on ${env_id[$name]}"
  grep -Eq '"total_timesteps": (3000|5000)' "$summary" || fail "$name: not the config's total_timesteps"
  grep -q "rle_$name.so" "$summary" || fail "$name: summary.json does not name rle_$name.so"
done
echo "four out-of-tree plugins built against the installed SDK and trained: ok"

# The template environment's spec names its score target: engine report normalises by it, as by
# a shipped environment's.
"$engine" report "$scratch/runs/my_env" --reps 100 --out "$scratch/report" > "$scratch/report.log" 2>&1 ||
  fail "engine report on my_env: $(cat "$scratch/report.log")"
grep -q "Corridor-v0 min .* tau 1$" "$scratch/report.log" || fail "engine report does not normalise Corridor-v0 by tau 1"
echo "engine report normalises the template environment by its spec's score target: ok"

# The template buffer is uniform replay written out: it trains byte for byte as the shipped one,
# and the template network gives the episodes of the shipped mlp of the same widths.
run my_replay uniform --set replay.plugin=uniform
for f in episodes updates eval; do
  cmp -s "$scratch/runs/my_replay/seed_1/$f.csv" "$scratch/uniform/my_replay/seed_1/$f.csv" ||
    fail "my_replay and uniform differ in $f.csv"
done
cmp -s "$scratch/runs/my_network/seed_1/episodes.csv" "$scratch/uniform/my_replay/seed_1/episodes.csv" ||
  fail "my_network and mlp [64, 64] differ in episodes.csv"
echo "my_replay trains as uniform, my_network as mlp: ok"

# A run of the template buffer stopped with SIGINT (after its first periodic checkpoint) and
# resumed has the records of the uninterrupted run: its save()/load() keep the whole state.
long=(--set experiment.total_timesteps=40000 --set experiment.checkpoint_interval=1000)
run my_replay whole "${long[@]}"
"$engine" run "$template/my_replay.toml" --plugin-path "$scratch/build" --out "$scratch/stopped" "${long[@]}" \
  > /dev/null 2>&1 &
pid=$!
stopped="$scratch/stopped/my_replay/seed_1"
until [ -f "$stopped/checkpoint.rle" ] || ! kill -0 "$pid" 2> /dev/null; do sleep 0.02; done
kill -INT "$pid" 2> /dev/null || true
status=0
wait "$pid" || status=$?
[ "$status" -eq 130 ] || fail "the run to interrupt exited with $status, not 130 (finished before the signal?)"
"$engine" run --resume "$stopped" --plugin-path "$scratch/build" > /dev/null
for f in episodes updates eval; do
  cmp -s "$stopped/$f.csv" "$scratch/whole/my_replay/seed_1/$f.csv" || fail "my_replay resumed differs in $f.csv"
done
echo "my_replay resumed from a checkpoint trains as uninterrupted: ok"

# --- engine check on each template plugin: the template's own CTest tests (rle_add_plugin_test) ---
ctest --test-dir "$scratch/build" --output-on-failure > "$scratch/ctest.log" 2>&1 || {
  cat "$scratch/ctest.log" >&2
  fail "engine check failed on a template plugin"
}
grep -q "100% tests passed, 0 tests failed out of 4" "$scratch/ctest.log" || fail "not the four check_* tests"
echo "engine check passes on the four template plugins: ok"

# --- the installed Python module: where Debian's python3 looks under the prefix, with rle's own
# plugins and the out-of-tree environment ---
[ "$python" = 1 ] || exit 0
site=$(echo "$scratch"/prefix/lib/python3*/dist-packages)
PYTHONPATH="$site" /usr/bin/python3 - "$scratch/build" <<'PY' || fail "the installed Python module"
import sys
import rle
assert "cartpole" in rle.environments() and "my_env" in rle.environments(sys.argv[1]), rle.environments(sys.argv[1])
env = rle.make("my_env", plugin_path=sys.argv[1], length=8)
obs, _ = env.reset(seed=1)
assert obs.shape == env.observation_space.shape, obs.shape
assert rle.make_vec("cartpole", 2).reset(seed=0)[0].shape == (2, 4)
PY
echo "the installed Python module steps rle's and an out-of-tree environment: ok"
