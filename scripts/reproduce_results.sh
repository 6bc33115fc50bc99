#!/usr/bin/env bash
# Regenerate every committed result of a system from the runner, in order: the reference
# runs and CI baselines of each benchmark, then the studies and the figures drawn from them.
#   bash scripts/reproduce_results.sh [SYSTEM ...]     (default: every registered system)
set -euo pipefail
cd "$(dirname "$0")/.."
systems=("$@")
if [ ${#systems[@]} -eq 0 ]; then
  mapfile -t systems < <(python -c "from nsa.systems import system_names; print('\n'.join(system_names()))")
fi
# every reference run and CI baseline says which of its outcomes are marginal (nsa/run/marginal.py)
marginal=$(python -c "from nsa.run.marginal import REFERENCE_DIRECTIONS as k; print(k)")
for system in "${systems[@]}"; do
  # name, ci_size and the command that plans its reachability ceiling, or "no" (the first
  # benchmark to name each ceiling file plans it, again by the command the committed file
  # names; the sweeps read it: nsa/benchmark/ceiling.py) of each benchmark file
  while read -r bench ci plans; do
    if [ "$plans" != "no" ]; then  # the command the committed ceiling file names
      eval "$plans"
    fi
    python -m nsa.bench "$system" --benchmark "$bench" --grid --marginal "$marginal" \
      --out "results/$system/$bench" --quiet
    if [ "$ci" != "None" ]; then
      python -m nsa.bench "$system" --benchmark "$bench" --grid --size "$ci" \
        --marginal "$marginal" --out "results/$system/$bench/ci" --quiet
    fi
  done < <(python -c "
from nsa.benchmark import benchmark_files, load_benchmark
from nsa.systems import get_system
from nsa.benchmark import ceiling
planned = set()
for name, path in benchmark_files(get_system('$system')).items():
    b = load_benchmark(path)
    plans = b.ceiling is not None and b.ceiling not in planned
    planned.add(b.ceiling)
    file = path.parent / str(b.ceiling)
    again = ceiling.read(file)['provenance']['command'] if plans and file.exists() else (
        f'python -m nsa.reachability $system {name} --study --quiet' if plans else 'no')
    print(name, b.ci_size, again)")
  case "$system" in  # each system's studies (docs/method.md, docs/baselines.md)
    unicycle)
      python scripts/design_study.py --out results/unicycle
      python scripts/robustness.py --out results/unicycle
      python scripts/target_study.py --out results/unicycle
      python scripts/tune.py --samples 32 --seed 101 ;;
    underwater_vehicle)
      for by in drag_scale mass_scale; do
        python -m nsa.report results/underwater_vehicle/mismatch --by "$by"
      done
      python scripts/tune.py --system underwater_vehicle --benchmark baselines \
        --starts midpoints --keep current_direction ;;
    tailed_robot)
      python scripts/tailed_robot_traps.py > results/tailed_robot/flight/traps.txt
      for bench in baselines jump righting; do
        python scripts/tune.py --system tailed_robot --benchmark "$bench" --samples 32 --seed 101
      done ;;
    underwater_heave | floating_arm)
      python scripts/tune.py --system "$system" --benchmark default --samples 32 --seed 101 ;;
  esac
done
python scripts/reproduce_figures.py
