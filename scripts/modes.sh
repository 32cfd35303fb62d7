#!/usr/bin/env bash
# The graph of processes against the closed loop in one process on N random scenes (seeds
# 0 … N−1, scan seed = scene seed), with a parameters file: every run's decisions must match
# step by step (scripts/same_decisions.py).
#   cargo build --release --workspace && scripts/modes.sh 100 bench/off_defaults.toml
set -euo pipefail
n=${1:?number of scenes}
params=${2:?a stage-parameters TOML}
here=$(cd "$(dirname "$0")/.." && pwd)
v="$here/target/release/vantage"
dir=$(mktemp -d)
same=0
for i in $(seq 0 $((n - 1))); do
  "$v" scene random --seed "$i" --out "$dir/s$i.toml" >/dev/null
  for mode in graph one; do
    flag=(); [ "$mode" = one ] && flag=(--in-process)
    # A run that ends without a grasp exits 1 and still writes its summary.
    "$v" run "${flag[@]}" --scene "$dir/s$i.toml" --seed "$i" --params "$params" --no-record \
      --prefix "vantage-modes-$$" --summary "$dir/$mode$i.json" >"$dir/$mode$i.log" 2>&1 || true
  done
  if python3 "$here/scripts/same_decisions.py" "$dir/graph$i.json" "$dir/one$i.json" >/dev/null; then
    same=$((same + 1))
  else
    echo "scene $i: the two modes differ (logs in $dir)"
  fi
done
echo "$same of $n scenes: the graph and the closed loop in one process decide the same"
[ "$same" -eq "$n" ]
