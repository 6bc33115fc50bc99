"""The dm_env environments (nsa.suite): dm_env's own conformance checks, and the same
trajectory as the batched runner for the same controller and start, for every system."""

import unittest

import numpy as np
import pytest
from dm_env import test_utils

from nsa import suite
from nsa.benchmark import benchmark_path, default_benchmark, load_benchmark
from nsa.run.rollout import rollout
from nsa.systems import get_system, system_names


class UnicycleEnvironmentTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        # 10 steps per episode, so the 20-step sequence of the mixin meets an episode's end
        return suite.load(
            "unicycle",
            "stabilize",
            task_kwargs={"random": 0},
            environment_kwargs={"time_limit": 0.02},
        )


@pytest.mark.parametrize("name", system_names())
def test_every_system_has_its_tasks(name):
    assert (name, "stabilize") in suite.ALL_TASKS
    env = suite.load(name, "stabilize")
    n = len(get_system(name).state_names)
    assert env.reset().observation["state"].shape == (n,)


def test_a_tasks_action_bounds_are_its_benchmarks_limits():
    env = suite.load("unicycle", "tight_limits")
    spec = env.action_spec()  # the benchmark's halved wheel-speed limits
    assert np.allclose(spec.minimum, -10.0) and np.allclose(spec.maximum, 10.0)


def env_trajectory(env, controller, limiting):
    ts = env.reset()
    states = [ts.observation["state"]]
    while not ts.last():
        o = ts.observation
        model = (env.task.model,) if controller.predicts else ()
        u = controller.command(
            o["error"][None], o["jacobian"][None], o["drift"][None], env.task.limits(o), *model
        )
        u = u[0] if isinstance(u, tuple) else u
        ts = env.step(env.task.controls(o, u[0], limiting))
        states.append(ts.observation["state"])
    return np.array(states), ts


# Every controller of every system's default benchmark (the vehicle's NSA is `psc`).
DEFAULT_CONTROLLERS = [
    (name, label)
    for name in system_names()
    for label in default_benchmark(get_system(name)).controllers
]


# The planners, on a benchmark of theirs: the environment hands them the model. A jump
# to its touchdown (scored there, and judged by its error there) and cut short of it by a
# time limit before the touchdown (judged at the time limit: the model knows the limit).
PLANNERS = [
    ("unicycle", "mpc", "nsa_mpc", 1.0),
    ("tailed_robot", "flight_mpc", "nsa_mpc", 0.1),
    ("tailed_robot", "jump_mpc", "nsa_mpc", 0.8),
    ("tailed_robot", "jump_mpc", "nsa_mpc", 0.3),
]


@pytest.mark.parametrize(
    "name, task, label, horizon",
    [(name, "stabilize", label, 1.0) for name, label in DEFAULT_CONTROLLERS] + PLANNERS,
)
def test_the_environment_runs_the_runners_trajectory(name, task, label, horizon):
    cls = get_system(name)
    bench = (
        default_benchmark(cls) if task == "stabilize" else load_benchmark(benchmark_path(cls, task))
    )
    system = bench.make_system(cls)
    controller = bench.build_controllers()[label]
    x0 = bench.initial_states(system)[len(bench.initial_states(system)) // 3]
    recorded = []
    run = rollout(
        system,
        controller,
        x0[None],
        bench.target_state(system),
        horizon,
        bench.tolerances(system),
        sensing=bench.sensing,
        limiting=bench.limiting(label),
        nthread=1,
        progress=False,
        observer=lambda k, batch, diverged: recorded.append(system.observe(batch).x[0]),
    )
    env = suite.load(
        name,
        task,
        task_kwargs={"initial": system.to_display(x0)},
        environment_kwargs={"time_limit": horizon},
    )
    states, last = env_trajectory(env, controller, bench.limiting(label))
    hold = bench.sensing.hold_steps(system.dt)
    runner = np.array(recorded)[::hold]
    assert states.shape == runner.shape
    assert np.abs(states - runner).max() < 1e-9
    assert np.abs(states[-1] - states[0]).max() > 1e-3  # it moved: the check is not vacuous
    # the time limit, not a divergence; or the scoring, where the runner scored the run
    assert last.discount == (0.0 if run.records["scored"][0] else 1.0)
