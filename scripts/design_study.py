"""The design study behind docs/method.md: NSA with one open choice changed at a time.

    python scripts/design_study.py [--size 9] [--out results/unicycle]

Each variant runs on the kinematic unicycle (nsa.run.kinematic) and under MuJoCo physics
(nsa.run.rollout) from the same grid (the benchmark's, at --size points per axis), with the
benchmark's horizon and tolerances. Writes design_study.json and design_study.md.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from nsa.benchmark import default_benchmark
from nsa.control import NSA
from nsa.control.nsa import avoidance_term
from nsa.core.linalg import bmv, left_pinv, null_direction
from nsa.run.kinematic import converged, simulate
from nsa.run.metrics import summarize
from nsa.run.rollout import rollout
from nsa.systems import Unicycle, get_system


@dataclass(frozen=True)
class Variant(NSA):
    """NSA with the orientation of t or the magnitude gamma chosen otherwise.

    t_rule: "lambda" (ours, t^T lambda >= 0), "fixed" (det [J | t] > 0, blind to lambda),
    "opposite" (t^T lambda <= 0). gamma: "norm" (ours, |lambda|) or "constant" (1). (Its own
    field: NSA's `orientation` takes only the two orientations relative to lambda.)
    """

    t_rule: str = "lambda"
    gamma: str = "norm"

    def command(self, e, J, f, limits=None):
        lam, J_pinv = self.lam(e), left_pinv.batch(J)
        t = null_direction.batch(J)
        if self.t_rule == "fixed":
            t = t * np.sign(np.einsum("bi,bi->b", t, np.cross(J[:, :, 0], J[:, :, 1])))[:, None]
            c = np.cross(lam, t)
            term = (
                np.linalg.norm(lam, axis=-1, keepdims=True)
                * c
                / np.maximum(np.linalg.norm(c, axis=-1, keepdims=True), 1e-300)
            )
        else:
            omega, table, skew = self.forms(*J.shape[-2:])
            term = avoidance_term.batch(
                lam, t, J, self.orient_band, self.switch_angle, 1.0, omega, table, skew
            )
            if self.t_rule == "opposite":
                term = -term
        if self.gamma == "constant":
            term = term / np.maximum(np.linalg.norm(lam, axis=-1, keepdims=True), 1e-300)
        return bmv(J_pinv, self.kK * lam + self.kN * term - f)


class ResidualCommand:
    """Mean |actuator command| over the steps from `start` on: what a controller still asks
    of the motors once it has (or has not) arrived. A command that vanishes at the goal
    gives about zero; one that chatters there does not."""

    def __init__(self, start: int):
        self.start, self.total, self.count = start, 0.0, 0

    def __call__(self, k, batch, diverged):
        if k >= self.start:
            self.total += float(np.abs(batch.ctrl).mean())
            self.count += 1

    def mean(self) -> float:
        return self.total / max(self.count, 1)


def variants(base: NSA) -> dict[str, Variant]:
    ours = Variant(**base.params())
    return {
        "ours: t towards lambda, gamma = |lambda| sat(t.lambda / (0.1 |lambda|))": ours,
        "sign only: delta = 1e-9 (gamma jumps where t.lambda = 0)": replace(ours, orient_band=1e-9),
        "delta = 0.3": replace(ours, orient_band=0.3),
        "delta = 1": replace(ours, orient_band=1.0),
        "t fixed by J: det [J | t] > 0": replace(ours, t_rule="fixed"),
        "t away from lambda": replace(ours, t_rule="opposite"),
        "constant gamma = 1": replace(ours, gamma="constant"),
        "ours, faster gains: kK = 0.5, kN = 3": replace(ours, kK=0.5, kN=3.0),
        "sign only, faster gains": replace(ours, kK=0.5, kN=3.0, orient_band=1e-9),
        "constant gamma, faster gains": replace(ours, kK=0.5, kN=3.0, gamma="constant"),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=9, help="points per swept axis")
    p.add_argument("--out", type=Path, default=Path("results/unicycle"))
    args = p.parse_args()

    system = Unicycle()
    benchmark = default_benchmark(get_system("unicycle")).with_overrides(size=args.size)
    x0, target = benchmark.initial_states(system), benchmark.target_state(system)
    tol = benchmark.tolerances(system)
    base = benchmark.build_controllers()["nsa"]
    rows = []
    for label, controller in variants(base).items():
        kinematic = converged(
            system, target, simulate(system, controller.command, x0, target, benchmark.horizon), tol
        ).mean()
        tail = ResidualCommand(round(benchmark.horizon / system.dt) - round(1.0 / system.dt))
        physics = summarize(
            rollout(
                system,
                controller,
                x0,
                target,
                benchmark.horizon,
                tol,
                progress=False,
                observer=tail,
            ).records,
            [m.name for m in system.measures],
        )
        rows.append(
            {
                "variant": label,
                "params": controller.params(),
                "kinematic_converged": float(kinematic),
                "mujoco": physics,
                "residual_command": tail.mean(),
            }
        )
        print(f"{kinematic:6.1%} {physics['converged_fraction']:6.1%}  {label}", flush=True)

    args.out.mkdir(parents=True, exist_ok=True)
    study = {
        "grid": benchmark.grid.to_json(),
        "horizon": benchmark.horizon,
        "tolerance": benchmark.tolerance,
        "variants": rows,
    }
    (args.out / "design_study.json").write_text(json.dumps(study, indent=2) + "\n")
    lines = [
        f"# NSA design study: {len(x0)} initial states of the unicycle benchmark",
        "",
        f"Made by `python scripts/design_study.py --size {args.size} --out {args.out}`;"
        " see docs/method.md.",
        "",
        "| variant | kinematic: final state within tolerance | MuJoCo: converged "
        "(held to the end) | final position error "
        "p50 / max [mm] | effort median [J] | saturated steps | wheel command in the "
        "last second, mean [rad/s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        m = r["mujoco"]
        err = m["final_error"]["position"]
        label = r["variant"].replace("|", "\\|")  # a bar would end the table cell
        lines.append(
            f"| {label} | {r['kinematic_converged']:.1%} | "
            f"{m['converged_fraction']:.1%} | {1e3 * err['p50']:.2f} / "
            f"{1e3 * err['max']:.2f} | {m['effort']['median']:.2f} | "
            f"{m['saturation']:.1%} | {r['residual_command']:.3g} |"
        )
    (args.out / "design_study.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
