#!/usr/bin/env bash
# usage: plot_figures.sh ENGINE CONFIG_DIR DATA_DIR PLOT_SCRIPT
# tools/plot end to end: a tiny DQN + TQN CartPole sweep (2 seeds, the TQN on a grid of two head
# counts), engine table (greedy traces), engine report, then every figure in png and pdf, with
# the paper's data overlaid; the Q-along-an-episode figure with its frames; then the
# paper-protocol figures of the paper's own logs, and tools/plot's bad-argument exit code.
# Installs python3-matplotlib (as root, as CI runs) if it is missing.
set -euo pipefail
engine=$1 configs=$2 data=$3 plot=$4
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

fail() { echo "plot_figures: FAIL: $*" >&2; exit 1; }
# expect DIR NAME...: DIR/NAME.png and DIR/NAME.pdf exist and are non-empty
expect() {
  local dir=$1 name fmt; shift
  for name in "$@"; do
    for fmt in png pdf; do
      [ -s "$dir/$name.$fmt" ] || fail "$dir/$name.$fmt missing or empty"
    done
  done
}

if ! /usr/bin/python3 -c 'import matplotlib' 2>/dev/null; then
  echo "plot_figures: installing python3-matplotlib" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -q python3-matplotlib >&2 || { apt-get update -q >&2 && apt-get install -y -q python3-matplotlib >&2; }
fi

brief=(--seeds 2 --set experiment.total_timesteps=2000 --set agent.learning_starts=100 --set agent.train_freq=4
  --jobs 2 --out "$work/sweep")
"$engine" sweep "$configs/dqn_cartpole.toml" "${brief[@]}" >"$work/sweep.log" 2>&1 \
  || { cat "$work/sweep.log" >&2; fail "engine sweep"; }
"$engine" sweep "$configs/tqn_cartpole.toml" --grid network.heads=1,2 "${brief[@]}" >"$work/sweep.log" 2>&1 \
  || { cat "$work/sweep.log" >&2; fail "engine sweep --grid"; }
"$engine" table "$work/sweep" --episodes 3 >"$work/table.log" 2>&1 || { cat "$work/table.log" >&2; fail "engine table"; }
"$engine" report "$work/sweep" --reps 200 --out "$work/report" >"$work/report.log" 2>&1 \
  || { cat "$work/report.log" >&2; fail "engine report"; }

"$plot" --report "$work/report" --runs "$work/sweep" --paper-data "$data/paper" >"$work/plot.log" 2>&1 \
  || { cat "$work/plot.log" >&2; fail "tools/plot on the sweep"; }
if grep -q "^plot: skipped" "$work/plot.log"; then cat "$work/plot.log" >&2; fail "a figure was skipped"; fi
expect "$work/report/figures" score_vs_episode_CartPole-v1 aggregates_paper aggregates_standard \
  sample_efficiency_paper_CartPole-v1 sample_efficiency_standard_CartPole-v1 \
  performance_profile_paper_CartPole-v1 performance_profile_standard_CartPole-v1 \
  q_vs_reward_CartPole-v1 q_over_episode_CartPole-v1 training_q_loss_CartPole-v1
# The figures' experiments: the paper's DQN and the two grid points of the TQN, apart.
for experiment in "DQN" "TQN heads=1" "TQN heads=2"; do
  grep -q "^standard,CartPole-v1,$experiment," "$work/report/sample_efficiency.csv" \
    || fail "no experiment '$experiment' in the report the figures are drawn from"
done
echo "plot_figures: sweep: $(tail -n 1 "$work/plot.log")"

# The paper's Figs. 9, 14, 19: max Q along a greedy episode with the frames of three steps.
run="$work/sweep/dqn_cartpole/seed_1693526400"
"$engine" eval "$run" --episodes 1 --frames "$work/frames" >"$work/eval.log" 2>&1 \
  || { cat "$work/eval.log" >&2; fail "engine eval --frames"; }
"$plot" --q-episode "$run" "$work/frames" --window 1,8 --marks 2,4,6 --out "$work/q_episode" \
  >"$work/plot_q.log" 2>&1 || { cat "$work/plot_q.log" >&2; fail "tools/plot --q-episode"; }
if grep -q "^plot: skipped" "$work/plot_q.log"; then cat "$work/plot_q.log" >&2; fail "the Q-episode figure was skipped"; fi
expect "$work/q_episode" q_episode_frames_dqn_cartpole_seed_1693526400

"$engine" report "$data/paper" --reps 200 --out "$work/paper" >"$work/paper.log" 2>&1 \
  || { cat "$work/paper.log" >&2; fail "engine report on the paper logs"; }
"$plot" --report "$work/paper" --paper-data "$data/paper" --out "$work/paper_figures" \
  >"$work/plot_paper.log" 2>&1 || { cat "$work/plot_paper.log" >&2; fail "tools/plot on the paper logs"; }
expect "$work/paper_figures" score_vs_episode_CartPole-v1 aggregates_paper \
  sample_efficiency_paper_CartPole-v1 performance_profile_paper_CartPole-v1
grep -q "^plot: skipped q_vs_reward" "$work/plot_paper.log" || fail "no note for the figures that need --runs"
echo "plot_figures: paper: $(tail -n 1 "$work/plot_paper.log")"

rc=0; "$plot" --report "$work/nowhere" 2>"$work/bad.err" || rc=$?
[ $rc -eq 2 ] || fail "a missing report directory exited $rc, not 2"
[ "$(wc -l <"$work/bad.err")" -eq 1 ] || fail "a missing report directory printed more than one line"
echo ok
