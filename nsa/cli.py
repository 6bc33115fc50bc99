"""What the command lines (`nsa.bench`, `nsa.render`) share: one-line errors, the options
that pick and override a benchmark, and reading them into a system and a benchmark."""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

from nsa.benchmark import Benchmark, benchmark_path, load_benchmark
from nsa.benchmark.controllers import ControllerEntry
from nsa.benchmark.grid import Axis
from nsa.benchmark.sensing import Sensing
from nsa.control import controller_class
from nsa.core.errors import ControllerError, UsageError
from nsa.run.sweep import check_memory
from nsa.systems import System, get_system, system_names


class OneLineParser(argparse.ArgumentParser):
    def error(self, message):  # one line, not argparse's usage block
        raise UsageError(message)


def assignments(items: list[str], what: str, parse) -> dict:
    """NAME=VALUE items, each VALUE parsed by `parse`."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"{what} is NAME=VALUE, got {item!r}")
        out[name] = parse(value)
    return out


def number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise UsageError(f"not a number: {text!r}") from None


def add_benchmark_options(p: argparse.ArgumentParser) -> None:
    """The system, its benchmark file, and the sensing a run applies."""
    p.add_argument("system", nargs="?", help=f"one of: {', '.join(system_names())}")
    p.add_argument(
        "--benchmark",
        metavar="NAME|FILE",
        help="which of the system's benchmarks (default: the one tagged default; "
        "--list shows them), or a benchmark file (.toml) of your own",
    )
    p.add_argument("--spec", type=Path, help=argparse.SUPPRESS)  # the old --benchmark FILE
    p.add_argument(
        "--model",
        type=Path,
        metavar="FILE",
        help="an MJCF file of your own for the system (it must have the joints, "
        "actuators and bodies the system reads)",
    )
    p.add_argument("--horizon", type=float, help="simulated seconds per run")
    p.add_argument(
        "--control-period",
        type=float,
        metavar="S",
        help="seconds between control updates, a multiple of the physics step "
        "(default: every step); the command is held in between",
    )
    p.add_argument(
        "--delay",
        type=float,
        metavar="S",
        help="measurement delay in seconds, a multiple of the physics step",
    )
    p.add_argument(
        "--noise",
        action="append",
        default=[],
        metavar="COMPONENT=STD",
        help="Gaussian noise on a measured state component or inner-loop rate (file units, "
        "degrees for angles, deg/s for turn rates)",
    )
    p.add_argument("--noise-seed", type=int, help="seed of --noise (default 0)")


def sensing_overrides(args: argparse.Namespace, base: Sensing) -> Sensing:
    noise = dict(base.noise)
    noise.update(assignments(args.noise, "--noise", number))
    return Sensing(
        control_period=base.control_period if args.control_period is None else args.control_period,
        delay=base.delay if args.delay is None else args.delay,
        noise=noise,
        seed=base.seed if args.noise_seed is None else args.noise_seed,
    )


def add_plugin_options(p: argparse.ArgumentParser) -> None:
    """A controller of your own, by import path, and its gains (docs/controllers.md)."""
    p.add_argument(
        "--controller",
        dest="plugin",
        metavar="MODULE:CLASS",
        help="also run this controller (a subclass of nsa.control.BaseController, "
        "imported by path), labelled by its `name`",
    )
    p.add_argument(
        "--gains",
        type=Path,
        metavar="FILE.toml",
        help="the --controller's gains: a TOML file of NAME = VALUE",
    )
    p.add_argument(
        "--gain",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a --controller gain (K=1,1,1 for a list; true/false); after --gains",
    )


def gain_value(text: str):
    """A gain as TOML reads it: 0.5, true, [1, 1, 1]; a bare 1,1,1 is a list."""
    text = text.strip()
    if "," in text and not text.startswith("["):
        text = f"[{text}]"
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        raise UsageError(f"--gain: not a number, boolean or list: {text!r}") from None


def plugin_controllers(args: argparse.Namespace) -> dict[str, ControllerEntry]:
    """{label: entry} of the --controller given, or {} without one."""
    plugin = getattr(args, "plugin", None)
    if plugin is None:
        if getattr(args, "gains", None) is not None or getattr(args, "gain", []):
            raise UsageError("--gains and --gain set the gains of a --controller; give one")
        return {}
    settings = {}
    if args.gains is not None:
        try:
            settings = tomllib.loads(args.gains.read_text())
        except OSError as err:
            raise ControllerError(f"cannot read gains file {args.gains}: {err.strerror}") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
            raise ControllerError(f"{args.gains}: not valid TOML: {err}") from None
    settings.update(assignments(args.gain, "--gain", gain_value))
    settings.pop("type", None)  # the type is the --controller path
    # a plug-in runs under its `name` (by default its class name, lower case)
    label = controller_class(plugin).name
    return {label: ControllerEntry.parse(label, {**settings, "type": plugin})}


def configure(args: argparse.Namespace) -> tuple[System, Benchmark, Path]:
    """The system, the benchmark as the arguments ask, and the benchmark's file; a
    BenchmarkError if anything does not fit."""
    if args.system is None:
        raise UsageError(f"which system? one of: {', '.join(system_names())}")
    cls = get_system(args.system)
    if args.spec is not None:
        if args.benchmark is not None:
            raise UsageError("give --benchmark FILE alone (--spec FILE is its old name)")
        print("nsa: --spec FILE is deprecated; give --benchmark FILE", file=sys.stderr)
        args.benchmark = str(args.spec)
    benchmark_file = benchmark_path(cls, args.benchmark)
    benchmark = load_benchmark(benchmark_file)
    if benchmark.system != cls.name:
        raise UsageError(
            f"{benchmark_file} is a benchmark of {benchmark.system!r}, not {cls.name!r}"
        )
    system = benchmark.make_system(cls, args.model)
    benchmark = benchmark.with_overrides(
        controllers=args.controllers.split(",") if args.controllers else None,
        size=args.size,
        axes=assignments(args.axis, "--axis", Axis.parse),
        samples=args.samples,
        seed=args.seed,
        horizon=args.horizon,
        tolerance=assignments(args.tol, "--tol", number),
        sensing=sensing_overrides(args, benchmark.sensing),
        extra_controllers=plugin_controllers(args),
    )
    points = benchmark.grid.size(benchmark.grid_names(system))  # before a grid too big is built
    check_memory(points, len(benchmark.controllers), getattr(args, "record_mb", 64.0))
    benchmark.check(system)
    return system, benchmark, benchmark_file
