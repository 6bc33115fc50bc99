#!/usr/bin/env bash
# NSA-MPC's settings on the tailed robot, measured on starts that are not the reference
# lattices (docs/method.md, "NSA-MPC", "NSA-MPC's base law" and "A Gauss-Newton step"):
# flight_tune's 128 starts (its own ceiling), 200 random flight starts and 200 random jump
# starts (seed 12). Each variant is nsa_mpc with flight_mpc's (or jump_mpc's) gains and
# planner settings, and:
#   range_slide   predictive sampling; NSA's base law with its range slide (range_gain 0.1)
#   no_slide      predictive sampling; NSA's base law without it (range_gain 0)
#   ikc_law       predictive sampling; IKC's base law (warm_start = false)
#   refine        no slide, and a Gauss-Newton step in the sampling (refine = 1: the
#                 planner benchmarks' setting)
# Prints each variant's row of the runner's table.
#   bash scripts/planner_tuning_study.sh [OUT]      (default: /tmp/planner_tuning)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-/tmp/planner_tuning}
mkdir -p "$out"
gains() {  # flight_mpc's nsa_mpc less the settings the variants set, with the task's kN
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
declare -A variant=(
  [range_slide]="--gain range_gain=0.1 --gain refine=0"
  [no_slide]="--gain range_gain=0.0 --gain refine=0"
  [ikc_law]="--gain warm_start=false --gain refine=0"
  [refine]="--gain range_gain=0.0 --gain refine=1"
)
while read -r task benchmark law starts; do
  for v in range_slide no_slide ikc_law refine; do
    row=$(python -m nsa.bench tailed_robot --benchmark "$benchmark" --grid $starts \
      --controllers nsa --controller nsa.control.mpc:NSAMPC --gains "$out/$law.toml" \
      ${variant[$v]} --out "$out/${task}_$v" --quiet | grep '^| nsa_mpc ')
    echo "$task $v (${variant[$v]}): $row"
  done
done <<'TASKS'
tune flight_tune flight
flight flight_mpc flight --samples 200 --seed 12
jump jump_mpc jump --samples 200 --seed 12
TASKS
