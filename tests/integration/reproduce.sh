#!/usr/bin/env bash
# tools/reproduce end to end on short runs (2 seeds, 3,000 steps, 500 bootstrap replications): every
# file it promises, with the rows it should have; run again, it skips the finished runs and
# writes the same tables.
set -euo pipefail
build_dir=$1
source_dir=$2
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
reproduce() {
  RLE_BUILD_DIR="$build_dir" "$source_dir/tools/reproduce" --out "$out" --seeds 2 --reps 500 \
    --set experiment.total_timesteps=3000 --set experiment.eval_freq=1000 "$@" > "$out/log" 2>&1 ||
    { cat "$out/log"; exit 1; }
}
fail() { echo "tools/reproduce: $1"; exit 1; }
reproduce
grep -q "^projected: " "$out/estimate.txt" || fail "no estimate"
for model in best final; do
  for env in Acrobot-v1 CartPole-v1 LunarLander-v2; do
    for net in DQN TQN; do
      grep -Eq "^$env +$net +2 " "$out/table2_$model.txt" || fail "table2_$model.txt has no row of 2 runs of $env $net"
    done
  done
done
rows() { echo $(($(wc -l < "$1") - 1)); }
(($(rows "$out/best_model_rules.csv") == 12)) || fail "best_model_rules.csv: not 12 runs"
(($(rows "$out/cartpole_seeds.csv") == 4)) || fail "cartpole_seeds.csv: not 4 runs"
(($(rows "$out/lunarlander_episodes.csv") == 160)) || fail "lunarlander_episodes.csv: not 4 runs x 2 models x 20 episodes"
(($(rows "$out/lunarlander_training.csv") == 4)) || fail "lunarlander_training.csv: not 4 runs"
(($(rows "$out/lunarlander_replay.csv") == 14)) || fail "lunarlander_replay.csv: not 14 reference episodes"
(($(rows "$out/lunarlander_policies.csv") == 2000)) || fail "lunarlander_policies.csv: not 2 policies x 1,000 episodes"
grep -Eq "^lunar_lander +heuristic " "$out/lunarlander_physics.txt" || fail "lunarlander_physics.txt: no heuristic row"
(($(rows "$out/curves_vs_paper.csv") == 6)) || fail "curves_vs_paper.csv: not the 6 curves the paper has"
grep -q "^all,12," "$out/timing.csv" || fail "timing.csv: no row of all 12 runs"
for f in report/report.json paper_logs_report/report.json figures/aggregates_paper.png; do
  test -s "$out/$f" || fail "no $f"
done
cp "$out/table2_best.txt" "$out/table2_first.txt"
reproduce
grep -q "skipped (already done)" "$out/log" || fail "the second call did not skip the finished runs"
cmp -s "$out/table2_best.txt" "$out/table2_first.txt" || fail "the second call wrote another table"
if "$source_dir/tools/reproduce" --out "$out/x" --box2d23 "$out" > "$out/log" 2>&1; then fail "--box2d23 without Box2D 2.3 ran"; fi
grep -q "not Box2D 2.3's source folder" "$out/log" && test ! -e "$out/x" || fail "--box2d23 without Box2D 2.3: $(cat "$out/log")"
echo "tools/reproduce: every file, the same tables again: ok"
