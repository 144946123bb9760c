#!/usr/bin/env bash
# Model vs baseline on 10 held-back random instances x 10 seeds (until `dbtrain bench` exists), for
# ROBOT (default unicycle1_v0): trains configs/train/ROBOT_medium.toml (and builds its dataset) if
# missing, then plans every trial with the default 2000-primitive library and with the models, 5 s and
# 4 iterations each, two trials at a time. Prints success, median time to first solution, first and
# best cost, and the median regrets.
#   scripts/heldout_compare.sh car1_v0
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/dbtrain
cargo build --release --quiet
robot=${1:-unicycle1_v0}
run=runs/${robot}_medium
[ -f "$run/state.json" ] || "$bin" train --config "configs/train/${robot}_medium.toml"
out=data/heldout_$robot
mkdir -p "$out"
"$bin" instances --robot "$robot" --count 10 --seed 777 --out "$out/instances"
config="$out/planner.toml"
sed 's/^time_limit_s = .*/time_limit_s = 5.0/' "configs/planner/$robot.toml" > "$config"
echo "max_iterations = 4" >> "$config"
trial() { # arm instance seed
    local extra=""
    [ "$1" = model ] && extra="--model $run"
    "$bin" plan --problem "$out/instances/$2.yaml" --config "$config" $extra --seed "$3" \
        --out "$out/$1_$2_$3.yaml" > "$out/$1_$2_$3.log" 2>&1 || true
}
export -f trial; export bin out run config
for arm in baseline model; do for i in $(seq -f %04g 0 9); do for s in $(seq 0 9); do
    echo "$arm $i $s"; done; done; done | xargs -P 2 -n 3 bash -c 'trial "$@"' _
python3 scripts/summarize_heldout.py "$out"
