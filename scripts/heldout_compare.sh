#!/usr/bin/env bash
# Model vs baseline on 10 held-back random instances x 10 seeds (until `dbtrain bench` exists), for the
# training config NAME (configs/train/NAME.toml, default unicycle1_v0_medium): trains it (and builds its
# dataset) if runs/NAME is missing, then plans every trial with the default 2000-primitive library and
# with the models, 5 s and 4 iterations each, two trials at a time. Prints success, median time to first
# solution, first and best cost, and the median regrets.
#   scripts/heldout_compare.sh car1_v0_medium
#   scripts/heldout_compare.sh unicycle1_v0      # the default models on the default dataset
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/dbtrain
cargo build --release --quiet
name=${1:-unicycle1_v0_medium}
train_config=configs/train/$name.toml
[ -f "$train_config" ] || { echo "no training config $train_config" >&2; exit 2; }
robot=$(sed -n 's/^robot *= *"\(.*\)".*/\1/p' "$train_config")
run=runs/$name
[ -f "$run/state.json" ] || "$bin" train --config "$train_config"
out=data/heldout_$name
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
