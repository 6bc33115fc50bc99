"""What the controller sees and how often: control period, measurement delay, sensor noise.

The physics keeps its own step. The command is computed every `control_period` seconds
from the state measured `delay` seconds earlier, plus seeded Gaussian noise on the control
state, and held between updates. Noise may also sit on the rates a system's inner loops
measure (System.rate_names: a vehicle's DVL speeds and gyro rate), read at every command.
Convergence is always judged on the true state. Values are in the benchmark file's units
(s; noise in the state's or the rate's units, degrees for angles and deg/s for turn rates).

`Sensing` holds these settings; `Measurement` applies them in the closed loop (nsa.run.rollout),
with noise from `point_normals`, a counter-based generator keyed by each start's global
index, so that a start senses the same noise whatever batch or chunk it runs in.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from nsa.core.errors import SensingError

if TYPE_CHECKING:  # no MuJoCo for the settings alone
    from nsa.systems import Observation, System


def _steps(seconds: float, dt: float, what: str) -> int:
    steps = seconds / dt
    if not math.isclose(steps, round(steps), rel_tol=0, abs_tol=1e-6):
        raise SensingError(
            f"{what} must be a whole number of physics steps ({dt:g} s), got {seconds:g} s"
        )
    return round(steps)


@dataclass(frozen=True)
class Sensing:
    control_period: float | None = None  # s; None: every physics step
    delay: float = 0.0  # s, between the measurement and the command it gives
    noise: dict[str, float] = field(default_factory=dict)  # std per state component
    seed: int = 0

    def validate(
        self, state_names: tuple[str, ...], dt: float, rate_names: tuple[str, ...] = ()
    ) -> None:
        if self.control_period is not None:
            if not (math.isfinite(self.control_period) and self.control_period > 0):
                raise SensingError(
                    f"control period must be positive and finite, got {self.control_period}"
                )
            _steps(self.control_period, dt, "the control period")
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise SensingError(f"delay must be non-negative and finite, got {self.delay}")
        _steps(self.delay, dt, "the delay")
        unknown = [k for k in self.noise if k not in (*state_names, *rate_names)]
        if unknown:
            rates = f"; its inner loops measure {', '.join(rate_names)}" if rate_names else ""
            raise SensingError(
                f"noise on unknown state components {', '.join(unknown)}; "
                f"the state is {', '.join(state_names)}{rates}"
            )
        for name, std in self.noise.items():
            if not (math.isfinite(std) and std >= 0):
                raise SensingError(f"noise of {name} must be non-negative and finite, got {std}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise SensingError(f"sensing seed must be a non-negative integer, got {self.seed}")

    def hold_steps(self, dt: float) -> int:
        """Physics steps between two control updates."""
        return (
            1
            if self.control_period is None
            else _steps(self.control_period, dt, "the control period")
        )

    def delay_steps(self, dt: float) -> int:
        return _steps(self.delay, dt, "the delay")

    def noise_std(self, names: tuple[str, ...]) -> np.ndarray:
        """Per named component (state or rate), in file units: the caller converts to
        internal units."""
        return np.array([self.noise.get(s, 0.0) for s in names])

    @property
    def ideal(self) -> bool:
        return self.control_period is None and self.delay == 0 and not any(self.noise.values())

    def to_json(self) -> dict:
        return {
            "control_period": self.control_period,
            "delay": self.delay,
            "noise": dict(self.noise),
            "seed": self.seed,
        }


def _splitmix(z: np.ndarray) -> np.ndarray:
    """The splitmix64 finaliser, a bijection of uint64 that mixes every bit (wraps mod 2^64)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def point_normals(seed: int, points: np.ndarray, draw: int, n: int) -> np.ndarray:
    """Standard normals (B, n), a pure function of (seed, global point index, draw number,
    component): counter-based, so that a point's noise does not depend on which other
    points share its batch, and a sweep split into chunks senses what it does whole."""
    # uint64 arrays throughout: numpy wraps array arithmetic silently, scalars would warn
    key = _splitmix(np.array([seed], dtype=np.uint64) ^ np.uint64(0x9E3779B97F4A7C15))
    key = _splitmix(_splitmix(key ^ np.asarray(points, dtype=np.uint64)) ^ np.uint64(draw))
    lanes = np.arange(2 * n, dtype=np.uint64) * np.uint64(0xD1B54A32D192ED03)
    bits = _splitmix(key[:, None] ^ lanes) >> np.uint64(11)  # 53 random bits each
    u = bits.astype(float) * 2.0**-53
    radius = np.sqrt(-2.0 * np.log(1.0 - u[:, :n]))  # Box-Muller; 1 - u in (0, 1]
    return radius * np.cos(2.0 * np.pi * u[:, n:])


# The rate sensors' noise is drawn from draw numbers this far up, apart from the state's.
RATE_DRAWS = 2**40


class Measurement:
    """What the controller is given: the true observation `lag` steps late, plus noise;
    and the noise on the rates its inner loops measure (System.rate_names), if any.

    The noise of a start at its d-th reading is drawn from (seed, its global index in the
    sweep, d) alone (point_normals), whatever batch it runs in."""

    def __init__(self, system: System, sensing: Sensing, points: np.ndarray):
        self.lag = sensing.delay_steps(system.dt)
        self.past: deque[Observation] = deque(maxlen=self.lag + 1)
        self.std = system.to_internal(sensing.noise_std(system.state_names))
        self.noisy = bool(self.std.any())
        scale = np.where(system.rate_angular, np.pi / 180.0, 1.0)  # deg/s -> rad/s
        self.rate_std = scale * sensing.noise_std(system.rate_names)
        self.seed = sensing.seed
        self.points = points  # the global index of each start of the batch
        self.draws = 0
        self.rate_draws = 0

    def record(self, obs: Observation) -> None:
        """Every step's true observation; copies, as the next step overwrites the batch."""
        self.past.append(obs._make(np.array(a) for a in obs) if self.lag else obs)

    def read(self) -> Observation:
        """The measurement a command is computed from: `lag` steps ago (or the first)."""
        obs = self.past[0]
        if self.noisy:
            noise = self.std * point_normals(self.seed, self.points, self.draws, len(self.std))
            self.draws += 1
            obs = obs._replace(x=obs.x + noise)
        return obs

    def rate_noise(self) -> np.ndarray | None:
        """Noise (B, len(rate_names)) on the inner loops' rates for this command, or None
        where they are exact."""
        if not self.rate_std.any():
            return None
        draw = RATE_DRAWS + self.rate_draws
        self.rate_draws += 1
        return self.rate_std * point_normals(self.seed, self.points, draw, len(self.rate_std))
