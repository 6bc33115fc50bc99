#!/usr/bin/env bash
# NSA-MPC's base law on the tailed robot (docs/method.md, "NSA-MPC", "NSA-MPC's base law"):
# the range slide in its nominal and tail (range_gain 0.1, NSA's own), none (0, the
# benchmarks' setting) and IKC's law instead (warm_start = false), each a variant of
# nsa_mpc with flight_mpc's (or jump_mpc's) gains and planner settings. On flight_tune's
# 128 starts (its own ceiling), on 200 random flight starts (seed 12) and on 200 random
# jump starts (seed 12), none of them the lattice the reference runs report.
# Prints each variant's row of the runner's table.
#   bash scripts/planner_base_law_study.sh [OUT]      (default: /tmp/planner_base_law)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-/tmp/planner_base_law}
mkdir -p "$out"
gains() {  # flight_mpc's nsa_mpc less range_gain and warm_start, with the jump's kN
  cat <<GAINS
K = [1.0, 1.0, 1.0]
kK = 8.0
kN = $1
orient_band = 0.1
orientation = "away"
plan_horizon = 0.2
knots = 8
tail = 0.4
replan = 0.01
GAINS
}
gains 24.0 > "$out/flight.toml"
gains 48.0 > "$out/jump.toml"
while read -r label benchmark law variant; do
  row=$(python -m nsa.bench tailed_robot --benchmark "$benchmark" --grid --controllers nsa \
    --controller nsa.control.mpc:NSAMPC --gains "$out/$law.toml" $variant \
    --out "$out/$label" --quiet | grep '^| nsa_mpc ')
  echo "$label ($benchmark $variant): $row"
done <<'VARIANTS'
tune_range_slide flight_tune flight --gain range_gain=0.1
tune_no_slide flight_tune flight --gain range_gain=0.0
tune_ikc_law flight_tune flight --gain warm_start=false
flight_range_slide flight_mpc flight --samples 200 --seed 12 --gain range_gain=0.1
flight_no_slide flight_mpc flight --samples 200 --seed 12 --gain range_gain=0.0
flight_ikc_law flight_mpc flight --samples 200 --seed 12 --gain warm_start=false
jump_range_slide jump_mpc jump --samples 200 --seed 12 --gain range_gain=0.1
jump_no_slide jump_mpc jump --samples 200 --seed 12 --gain range_gain=0.0
jump_ikc_law jump_mpc jump --samples 200 --seed 12 --gain warm_start=false
VARIANTS
