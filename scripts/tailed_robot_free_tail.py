"""The tailed robot's flight benchmark with the tail's stops out of reach: the same lattice,
controllers, gains and horizon, on a copy of the model whose two tail joints range over
+-1000 deg instead of +-90 deg (the 10 rad/s servos turn at most 860 deg in the 1.5 s
horizon, so no stop is ever reached and control_range never narrows). What the stops cost
is then measured rather than argued (docs/method.md, "The tailed robot's joint ranges").

    python scripts/tailed_robot_free_tail.py --out results/tailed_robot/flight_free_tail

The copy is a diagnostic, not a robot: a real 2-DoF tail hits the body at about +-90 deg.
It is written into the output folder beside the results, so that the command the summary
records runs again as it stands.
"""

import argparse
from pathlib import Path

from nsa import bench
from nsa.run.marginal import REFERENCE_DIRECTIONS
from nsa.systems import get_system

STOPS = 'range="-90 90"'  # the tail joints' default class, both hinges
OUT_OF_REACH = 'range="-1000 1000"'


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    source = Path(get_system("tailed_robot")().source)
    text = source.read_text()
    if text.count(STOPS) != 1:
        raise SystemExit(f"{source}: expected the tail's range {STOPS} once")
    args.out.mkdir(parents=True, exist_ok=True)
    model = args.out / "tailed_robot_free_tail.xml"
    model.write_text(text.replace(STOPS, OUT_OF_REACH))
    argv = ["tailed_robot", "--benchmark", "flight", "--grid", "--model", str(model)]
    argv += ["--marginal", str(REFERENCE_DIRECTIONS)]  # as every reference run
    return bench.main([*argv, "--out", str(args.out), "--quiet"])


if __name__ == "__main__":
    raise SystemExit(main())
