#!/usr/bin/env bash
# usage: slurm_sweep.sh ENGINE CONFIG_DIR
# `engine sweep --backend slurm` against a real single-node SLURM cluster on loopback
# (tools/slurm-ci.sh): 2 configs x 2 seeds as one job array, then the same sweep again (must skip
# everything and submit nothing), then the local backend, whose records must be byte-identical;
# last, a sweep killed (-9) while its job array runs: a restart is refused while the array is in
# SLURM's queue (two writers per run otherwise), and completes the sweep once it has left.
set -euo pipefail
engine=$1 configs=$2
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
. "$here/../../tools/slurm-ci.sh"

out=$(mktemp -d) out2=$(mktemp -d) out3=$(mktemp -d) logs=$(mktemp -d)
names=(dqn_cartpole dqn_acrobot) seeds=(1693526400 1693612800)
t0=$SECONDS

fail() { echo "slurm_sweep: FAIL: $*" >&2; exit 1; }
cleanup() {
  local rc=$?
  if [ $rc -ne 0 ]; then  # the evidence goes before slurm_down deletes it
    for f in "$logs"/* "$out"/slurm/*.sh "$out"/logs/*.log "$SLURM_CI_DIR"/slurm*.log; do
      if [ -s "$f" ]; then echo "---- $f (tail)"; tail -n 15 "$f"; fi
    done >&2
  fi
  slurm_down
  rm -rf "$out" "$out2" "$out3" "$logs"
}
trap cleanup EXIT

# sweep NAME BACKEND OUT: the sweep under test; stdout/stderr kept in $logs/NAME.{out,err}
sweep() {
  local rc=0 t=$SECONDS
  "$engine" sweep "$configs/dqn_cartpole.toml" "$configs/dqn_acrobot.toml" --seeds 2 \
    --set experiment.total_timesteps=1500 --set experiment.eval_episodes=2 --jobs 2 \
    --backend "$2" --out "$3" >"$logs/$1.out" 2>"$logs/$1.err" || rc=$?
  [ $rc -eq 0 ] || fail "$1 sweep exited $rc"
  echo "slurm_sweep: $1 sweep ($2 backend) exited 0 in $((SECONDS - t)) s"
}
# table_has NAME STATUS: the closing table lists every run with STATUS (and nothing else)
table_has() {
  local n s rows
  rows=$(tail -n +2 "$logs/$1.out" | grep -c .) || true
  [ "$rows" -eq 4 ] || fail "$1 sweep: closing table has $rows runs, expected 4"
  for n in "${names[@]}"; do
    for s in "${seeds[@]}"; do
      grep -Eq "^$n +$s +$2( |\$)" "$logs/$1.out" || fail "$1 sweep: $n seed $s is not '$2' in the closing table"
    done
  done
}

slurm_install
slurm_up
echo "slurm_sweep: cluster ready after $((SECONDS - t0)) s"

# 1. the SLURM sweep
sweep first slurm "$out"
for n in "${names[@]}"; do
  for s in "${seeds[@]}"; do
    for f in summary.json episodes.csv updates.csv model_final.pt; do
      [ -s "$out/$n/seed_$s/$f" ] || fail "missing $out/$n/seed_$s/$f"
    done
  done
done
grep -q '"backend": "slurm"' "$out/manifest.json" || fail 'manifest.json does not say "backend": "slurm"'
table_has first 'done'
for f in tasks.sh job.sh; do [ -s "$out/slurm/$f" ] || fail "no $out/slurm/$f"; done
[ "$(wc -l <"$out/slurm/tasks.sh")" -eq 4 ] || fail "tasks.sh does not hold 4 tasks"
jid=$(sed -n 's/^sweep: submitted job array \([0-9]*\) .*/\1/p' "$logs/first.err")
[ -n "$jid" ] || fail "first sweep did not report 'submitted job array'"
# the runs really went through SLURM: every array task is known to slurmctld, and completed
states=$(slurm_wait "$jid" 30) || fail "job array $jid: not every task COMPLETED: ${states//$'\n'/, }"
[ "$(grep -c ' COMPLETED$' <<<"$states")" -eq 4 ] || fail "job array $jid: expected 4 tasks, got: ${states//$'\n'/, }"
jobs_before=$(squeue -h -t all -o %F | sort -u)

# 2. the same sweep again: everything done, nothing submitted
sweep again slurm "$out"
table_has again 'skipped \(already done\)'
! grep -q 'submitted job array' "$logs/again.err" || fail "second sweep resubmitted: $(cat "$logs/again.err")"
[ "$(squeue -h -t all -o %F | sort -u)" = "$jobs_before" ] || fail "second sweep submitted a job to SLURM"

# 3. the local backend: the same records, byte for byte
sweep local local "$out2"
table_has local 'done'
for n in "${names[@]}"; do
  for s in "${seeds[@]}"; do
    for f in episodes.csv updates.csv; do
      cmp -s "$out/$n/seed_$s/$f" "$out2/$n/seed_$s/$f" || fail "$n/seed_$s/$f differs between slurm and local backends"
    done
  done
done

# 4. the sweep process dies while its job array runs
"$engine" sweep "$configs/dqn_cartpole.toml" "$configs/dqn_acrobot.toml" --seeds 2 \
  --set experiment.total_timesteps=20000 --set experiment.eval_episodes=2 --jobs 2 \
  --backend slurm --out "$out3" >"$logs/killed.out" 2>"$logs/killed.err" &
pid=$!
for _ in $(seq 600); do grep -q 'submitted job array' "$logs/killed.err" && break; sleep 0.1; done
kill -9 "$pid"
wait "$pid" 2>/dev/null || true
kid=$(sed -n 's/^sweep: submitted job array \([0-9]*\) .*/\1/p' "$logs/killed.err")
[ -n "$kid" ] || fail "killed sweep did not report 'submitted job array'"
rc=0
"$engine" sweep "$configs/dqn_cartpole.toml" "$configs/dqn_acrobot.toml" --seeds 2 \
  --set experiment.total_timesteps=20000 --set experiment.eval_episodes=2 --jobs 2 \
  --backend slurm --out "$out3" >"$logs/early.out" 2>"$logs/early.err" || rc=$?
[ $rc -eq 2 ] || fail "restart while job array $kid runs exited $rc, expected 2"
grep -q "job array $kid of an earlier start of this sweep is still in SLURM's queue" "$logs/early.err" ||
  fail "restart while job array $kid runs: $(cat "$logs/early.err")"
slurm_wait "$kid" 120 >/dev/null || fail "job array $kid did not complete"
rc=0
"$engine" sweep "$configs/dqn_cartpole.toml" "$configs/dqn_acrobot.toml" --seeds 2 \
  --set experiment.total_timesteps=20000 --set experiment.eval_episodes=2 --jobs 2 \
  --backend slurm --out "$out3" >"$logs/after.out" 2>"$logs/after.err" || rc=$?
[ $rc -eq 0 ] || fail "restart after job array $kid exited $rc: $(cat "$logs/after.err")"
for n in "${names[@]}"; do
  for s in "${seeds[@]}"; do [ -s "$out3/$n/seed_$s/summary.json" ] || fail "killed sweep: no $n/seed_$s/summary.json"; done
done

echo "slurm_sweep: ok (4 runs through SLURM job array $jid, rerun skipped all, identical to local; a killed" \
  "sweep's restart refused while array $kid ran, completed after; $((SECONDS - t0)) s)"
