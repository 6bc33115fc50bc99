"""dm_env environments of every registered system, built like dm_control's suite: a
`control.Environment` around the system's MJCF and a `Task` per benchmark.

    env = nsa.suite.load("unicycle", "stabilize")   # the default benchmark's task
    env = nsa.suite.load("unicycle", "full_state", task_kwargs={"initial": [1, 1, 90]})
    nsa.suite.ALL_TASKS                             # (system, task) pairs

A task is a benchmark file: its target, its limits (the model's actuator ranges as the file
changes them), its horizon (the time limit), its tolerances and its control period (the
environment's control step). Delay and noise are left to the agent. An episode starts from
`initial` (file units, degrees) or from a uniform draw in the grid's box.

- action: actuator controls, `BoundedArray` (nu,) from the actuators' ctrlrange (+-inf
  where an actuator is unlimited). MuJoCo clamps a control to its range; a system whose
  admissible range narrows with the state gives it as the observation `control_range`, and
  `env.task.controls(obs, u)` makes the controls of an input u the runner's way, and
  `env.task.limits(obs)` gives a controller the limits (InputLimits, one point).
- planners: `env.task.model` is the episode's model of the plant (System.prediction, None
  where the system has none), which a planning controller takes as its fifth argument;
  the episode ends at the environment's time limit, as the model knows.
- observation: `state` x (file units are not used here: radians), `error` e = x_d (-) x,
  `jacobian` J, `drift` f, `input_map` G and `input_offset` c (controls = G u + c),
  `control_range`, `range_gradient` (the gradient in u of the system's joint-range
  barrier, System.range_barrier; zeros where it has none) and `measures`, the
  benchmark's error measures in their units.
- reward: 1 where every measure is within its tolerance; outside, the product over measures
  of dm_control's `rewards.tolerance(measure, bounds=(0, tol), margin=MARGIN * tol)`, a
  Gaussian that falls to 0.1 at MARGIN tolerances beyond the bound.
- termination: on divergence (a MuJoCo warning or a non-finite state) and where the system
  scores the run (System.scored: a jump at touchdown), discount 0; at the time limit (the
  horizon), discount 1.
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control.mujoco import Physics as _Physics
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_control.utils import rewards
from dm_env import specs

from nsa.benchmark import Benchmark, benchmark_files, benchmark_path, load_benchmark
from nsa.benchmark.grid import Axis
from nsa.control.base import InputLimits
from nsa.control.limits import actuator_commands
from nsa.core.gl import import_mujoco
from nsa.systems import OneData, System, get_system, system_names
from nsa.systems.actuators import actuator_ranges

mujoco = import_mujoco()  # through the guard, as everywhere in the package

MARGIN = 100.0  # tolerances beyond the bound at which the shaped reward is 0.1
DEFAULT_TASK = "stabilize"  # the system's default benchmark


class Physics(_Physics):
    """dm_control's Physics, stepped the runner's way: the system's `before_step` hook
    before every physics step, mj_step, then the derived fields that `observe` reads
    (System.observe_stage) brought up to date. A divergence is recorded instead of raised,
    so that the task ends the episode where the benchmark marks the point diverged."""

    diverged = False
    hook = None  # called before every physics step
    observe_stage = int(mujoco.mjtStage.mjSTAGE_NONE)

    def step(self, nstep: int = 1) -> None:
        for _ in range(nstep):
            if self.hook is not None:
                self.hook()
            try:
                super().step(1)  # plain mj_step: the Environment sets legacy_step=False
            except control.PhysicsError:
                self.diverged = True
            if self.observe_stage > int(mujoco.mjtStage.mjSTAGE_NONE):
                mujoco.mj_forward(self.model.ptr, self.data.ptr)  # the state is unchanged
            if self.diverged or not np.isfinite(self.data.qpos).all():
                self.diverged = True
                break

    def after_reset(self):
        self.diverged = False
        super().after_reset()


class SingleSim(OneData):
    """One MjData seen as a batch of one, with `expand` as a Batch has it: a (1, ...) view
    of a model field, which the environment's own model makes per-simulation already (a
    system that sets the medium's velocity per simulation writes it there)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        super().__init__(data)
        self._model = model

    def expand(self, field: str) -> np.ndarray:
        obj = self._model
        for part in field.split("."):
            obj = getattr(obj, part)
        return obj[None]


class Stabilize(control.Task):
    """Bring the system to the benchmark's target and hold it there."""

    def __init__(
        self, system: System, benchmark: Benchmark, initial=None, random=None, time_limit=None
    ):
        self.system, self.bench = system, benchmark
        # when an episode ends (the environment's time limit), for a planner's model
        self.time_limit = benchmark.horizon if time_limit is None else float(time_limit)
        self.target = benchmark.target_state(system)
        self.tolerance = benchmark.tolerances(system)
        self.initial = None if initial is None else system.to_internal(initial)
        self.random = (
            random if isinstance(random, np.random.RandomState) else np.random.RandomState(random)
        )
        self.ctrlrange = actuator_ranges(system.model)[0]

    def draw_initial(self) -> np.ndarray:
        """A start (internal units): `initial`, or uniform in the grid's box."""
        if self.initial is not None:
            return self.initial
        comps = self.bench.grid.components
        values = [
            self.random.uniform(v.min, v.max) if isinstance(v, Axis) else v
            for v in (comps[name] for name in self.system.initial_names)
        ]
        return self.system.to_internal(values)

    def initialize_episode(self, physics):
        x0 = np.atleast_2d(self.draw_initial())
        self.system.check_state(x0, "initial state")
        # One adapter for the episode: a system may keep the sim it was set up on.
        self.sim = sim = SingleSim(physics.model.ptr, physics.data.ptr)
        self.system.set_state(sim, x0)  # forward() follows the reset
        physics.hook = lambda: self.system.before_step(sim)
        physics.observe_stage = self.system.observe_stage
        # A planner's model of the plant, as the runner makes it: one per episode.
        period = self.bench.sensing.hold_steps(self.system.dt) * self.system.dt
        predicts, ends = self.system.predicts, self.time_limit
        self.model = self.system.prediction(sim, self.target, period, ends) if predicts else None

    def before_step(self, action, physics):
        physics.set_control(np.asarray(action, dtype=float))

    def action_spec(self, physics):
        m = self.system.model
        names = "\t".join(m.actuator(i).name for i in range(m.nu))
        return specs.BoundedArray(
            (m.nu,), float, self.ctrlrange[:, 0], self.ctrlrange[:, 1], name=names
        )

    def observation_spec(self, physics):
        n, m = self.system.n, len(self.system.input_names)
        nu, k = self.system.model.nu, len(self.system.measures)
        shapes = {
            "state": (n,),
            "error": (n,),
            "jacobian": (n, m),
            "drift": (n,),
            "input_map": (nu, m),
            "input_offset": (nu,),
            "control_range": (nu, 2),
            "range_gradient": (m,),
            "measures": (k,),
        }
        return collections.OrderedDict(
            (key, specs.Array(s, float, name=key)) for key, s in shapes.items()
        )

    def _sim(self, physics):
        sim = getattr(self, "sim", None)
        return sim if sim is not None else SingleSim(physics.model.ptr, physics.data.ptr)

    def get_observation(self, physics):
        sim = self._sim(physics)
        obs = self.system.observe(sim)
        e = self.system.error(self.target, obs.x)
        G, c = self.system.actuator_map(sim)
        barrier = self.system.range_barrier(sim)  # None: no joint range to keep
        values = {
            "state": obs.x,
            "error": e,
            "jacobian": obs.J,
            "drift": obs.f,
            "input_map": G,
            "input_offset": c,
            "control_range": self.system.control_range(sim),
            "range_gradient": np.zeros((1, G.shape[-1])) if barrier is None else barrier,
            "measures": self.system.measure(e),
        }
        return collections.OrderedDict(
            (key, np.array(v[0], dtype=float)) for key, v in values.items()
        )

    def get_reward(self, physics):
        measured = self.get_observation(physics)["measures"]
        if not np.isfinite(measured).all():
            return 0.0
        return float(
            np.prod(
                [
                    rewards.tolerance(
                        v,
                        bounds=(0.0, tol),
                        margin=MARGIN * tol,
                        sigmoid="gaussian",
                        value_at_margin=0.1,
                    )
                    for v, tol in zip(measured, self.tolerance)
                ]
            )
        )

    def get_termination(self, physics):
        scored = self.system.scored(self._sim(physics))  # e.g. a jump at touchdown
        if physics.diverged or (scored is not None and bool(scored[0])):
            return 0.0
        return None

    def limits(self, observation) -> InputLimits:
        """The observation's input limits as a controller takes them (one point)."""
        one = {k: np.asarray(v)[None] for k, v in observation.items()}  # a batch of one
        ranges = one["control_range"]
        return InputLimits(
            one["input_map"],
            one["input_offset"],
            ranges[..., 0],
            ranges[..., 1],
            one["range_gradient"],
        )

    def controls(self, observation, u: np.ndarray, limiting: str = "scale") -> np.ndarray:
        """The actuator controls of input u (m,), as the runner makes them: G u + c, then
        into the admissible range (`control_range`): clipped per actuator ("clip"), or
        scaled, as a whole without drift and with the drift's cancellation kept with it;
        zeros where they would not be finite (where the runner fails the point)."""
        batch = {k: np.asarray(v)[None] for k, v in observation.items()}  # one point
        G, c = batch["input_map"], batch["input_offset"]
        u = np.asarray(u, dtype=float)[None]
        ranges = batch["control_range"]
        return actuator_commands(G, u, c, ranges, limiting, batch["jacobian"], batch["drift"])[0][0]


def tasks(system_name: str) -> tuple[str, ...]:
    """A system's task names: "stabilize" (its default benchmark), then every benchmark."""
    return (DEFAULT_TASK, *benchmark_files(get_system(system_name)))


ALL_TASKS = tuple((name, task) for name in system_names() for task in tasks(name))


def load(
    system_name: str,
    task: str = DEFAULT_TASK,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
    model=None,
) -> control.Environment:
    """The dm_env environment of `system_name`'s `task` (see the module docstring).
    task_kwargs: `initial` (a start in file units) and `random` (a seed or RandomState)."""
    cls = get_system(system_name)
    benchmark = load_benchmark(benchmark_path(cls, None if task == DEFAULT_TASK else task))
    system = benchmark.make_system(cls, model)
    benchmark.check(system)
    physics = Physics.from_model(wrapper.MjModel(system.model))
    env_kwargs = {
        "time_limit": benchmark.horizon,
        "legacy_step": False,
        "n_sub_steps": benchmark.sensing.hold_steps(system.dt),
        **(environment_kwargs or {}),
    }
    task = Stabilize(system, benchmark, time_limit=env_kwargs["time_limit"], **(task_kwargs or {}))
    return control.Environment(physics, task, **env_kwargs)
