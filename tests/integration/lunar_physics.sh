#!/usr/bin/env bash
# tools/lunar_physics on the lunar_lander plugin (Box2D 2.4.1): the reference episodes replayed
# (within the parity tolerance before the first contact, the same first contacts, none bit-identical,
# and the heuristic's landing that comes to rest on Box2D 2.3 still awake at its last reference
# step here), random and heuristic play, and bad input (exit 2, one line, no file).
set -euo pipefail
tool=$1/bin/lunar_physics
reference=$2/gymnasium
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
fail() { echo "lunar_physics: $1"; exit 1; }

"$tool" replay "$reference" --out "$out/replay.csv"
(($(wc -l < "$out/replay.csv") == 15)) || fail "replay.csv: not 14 episodes"
python3 - "$out/replay.csv" <<'PY' || exit 1
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
for r in rows:
    where = f"{r['source']} {r['episode']}"
    assert float(r["max_obs_diff_before_contact"]) <= 1e-2, f"{where}: |obs diff| {r['max_obs_diff_before_contact']} before contact"
    assert r["first_contact"] == r["reference_first_contact"], f"{where}: first contact {r['first_contact']} vs {r['reference_first_contact']}"
    assert r["identical_rows"] == "0", f"{where}: Box2D 2.4.1 bit-identical to 2.3 ({r['identical_rows']} rows)"
ll02 = next(r for r in rows if r["episode"] == "ll02")
assert (ll02["reference_end"], ll02["end"]) == ("rest", "open"), f"ll02 ends {ll02['end']}, reference {ll02['reference_end']}"
assert sum(r["end"] == r["reference_end"] for r in rows) == 13, "the other 13 episodes end as the reference's"
PY

"$tool" policies --episodes 50 --out "$out/policies.csv"
python3 - "$out/policies.csv" <<'PY' || exit 1
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert len(rows) == 100, f"{len(rows)} rows, not 2 x 50"
mean = {p: statistics.fmean(float(r["return"]) for r in rows if r["policy"] == p) for p in ("random", "heuristic")}
assert mean["heuristic"] > 150 and mean["random"] < -100, f"mean returns {mean}"
rest = [r for r in rows if r["end"] == "rest"]
assert all(r["policy"] == "heuristic" and float(r["return"]) > 0 and r["first_contact"] for r in rest), "a rest without landing"
assert len(rest) >= 40, f"the heuristic came to rest in {len(rest)} of 50"
PY

bad() {  # expected exit 2 and one line naming $1
  local needle=$1; shift
  if "$tool" "$@" > "$out/stdout" 2> "$out/stderr"; then fail "$* succeeded"; else code=$?; fi
  ((code == 2)) || fail "$*: exit $code, not 2"
  (($(wc -l < "$out/stderr") == 1)) && grep -q -- "$needle" "$out/stderr" || fail "$*: $(cat "$out/stderr")"
}
bad "no $out/none/lunarlander_cases.csv" replay "$out/none" --out "$out/x.csv"
cp "$out/policies.csv" "$out/policies.before"
bad "lunar_landr" policies --env lunar_landr --out "$out/policies.csv"
cmp -s "$out/policies.csv" "$out/policies.before" || fail "a failed call changed the file it was given"
mkdir "$out/reference" && cp "$reference"/lunarlander_*.csv "$out/reference" && chmod u+w "$out/reference"/*
sed -i 2d "$out/reference/lunarlander_trajectories.csv"  # an episode without its t = 0 row
bad "$out/reference/lunarlander_trajectories.csv is no LunarLander reference file" replay "$out/reference" --out "$out/x.csv"
bad "environment plugin 'cartpole' is no LunarLander: 4 observations and 2 actions" replay "$reference" --env cartpole --out "$out/x.csv"
bad "cannot write $out/no/x.csv" policies --out "$out/no/x.csv"
bad "--out is required" policies
test ! -e "$out/x.csv" && test -z "$(ls "$out" | grep "part\|tmp")" || fail "a failed call wrote a file"
echo "lunar_physics: replay, policies and bad input: ok"
