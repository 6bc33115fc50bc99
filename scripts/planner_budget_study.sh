#!/usr/bin/env bash
# NSA-MPC on the tailed robot's flight task at other budgets and windows than
# flight_mpc.toml sets: on the 40 random starts of its box (seed 11) that those settings
# were picked on, one run per variant of nsa_mpc with flight_mpc's gains (docs/method.md,
# "NSA-MPC", "A larger budget"). Prints each variant's row of the runner's table.
#   bash scripts/planner_budget_study.sh [OUT]      (default: /tmp/planner_budget)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-/tmp/planner_budget}
mkdir -p "$out"
cat > "$out/gains.toml" <<'GAINS'
# flight_mpc.toml's nsa_mpc, less the settings the variants set
K = [1.0, 1.0, 1.0]
kK = 8.0
kN = 24.0
orient_band = 0.1
orientation = "away"
range_gain = 0.0
replan = 0.01
refine = 1
GAINS
while read -r label variant; do
  row=$(python -m nsa.bench tailed_robot --benchmark flight_mpc --grid --samples 40 --seed 11 \
    --controllers nsa --controller nsa.control.mpc:NSAMPC --gains "$out/gains.toml" $variant \
    --out "$out/$label" --quiet | grep '^| nsa_mpc ')
  echo "$label ($variant): $row"
done <<'VARIANTS'
flight_mpc --gain plan_horizon=0.2 --gain knots=8 --gain tail=0.4
samples_32_rounds_3 --gain plan_horizon=0.2 --gain knots=8 --gain tail=0.4 --gain samples=32 --gain iterations=3
spread_1 --gain plan_horizon=0.2 --gain knots=8 --gain tail=0.4 --gain spread=1.0
plan_0.4 --gain plan_horizon=0.4 --gain knots=8 --gain tail=0.4
plan_0.4_tail_0.8 --gain plan_horizon=0.4 --gain knots=8 --gain tail=0.8
plan_0.6 --gain plan_horizon=0.6 --gain knots=8 --gain tail=0.6 --gain substeps=3
plan_1 --gain plan_horizon=1.0 --gain knots=10 --gain tail=0.5 --gain substeps=4
plan_1_samples_32_rounds_3 --gain plan_horizon=1.0 --gain knots=10 --gain tail=0.5 --gain substeps=4 --gain samples=32 --gain iterations=3
plan_1.5 --gain plan_horizon=1.5 --gain knots=12 --gain tail=0.0 --gain substeps=5
VARIANTS
