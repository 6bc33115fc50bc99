"""Model-predictive control with and without null-space avoidance: `mpc` and `nsa_mpc`.

Both plan, at every command, a path of inputs over a receding horizon on the controller's
model of the plant (the system's kinematics xdot = f + J(x) u, System.prediction) and act
with the plan's first input. The plan holds one input over each of `knots` equal parts of
`plan_horizon`. Its cost, with lambda = K e along the predicted path and P_N = I - J J+ the
projector onto the null space of J+ at each predicted state,

    C = running * sum_k h V_k + terminal * V_H + effort * sum_k h |u_k|^2 / 2,
    V = (|lambda|^2 + avoid |P_N lambda|^2) / 2,

weighs the part of the error that no input can reduce now `1 + avoid` times (docs/method.md,
"NSA-MPC"). The planner is predictive sampling (Howell et al. 2022, MuJoCo MPC): from a
nominal plan, `iterations` rounds each try `samples` plans around the best so far, spread
over `spread` times the input that would take the error away over the plan (at most half
its range; sample_scale), `shrink`ing each round, and keep the cheapest; the
nominal is the base law (IKC for `mpc`, NSA for `nsa_mpc`) run on the model, and every
plan is followed by that law over a `tail`, its cost to go. With `refine`, the first
rounds also run the best plan's forward differences, and the round after each tries the
Levenberg-Marquardt steps they give on the cost's least-squares form (plan_residuals,
lm_steps) beside its samples: a Gauss-Newton step within the same rounds. A plan is never
dearer than its nominal on the model (elitism), and the last command's plan, moved on by
the time since (the model's `period`), competes with it, so that the commands follow a
plan rather than chatter. Where the model tells when the run will be scored (a jump's
touchdown, System.time_to_score), the cost stops there, and where the run is judged there
(scored before its episode ends) the error then is all it counts. With `replan` the
planner plans only every `replan` seconds and follows its plan in between (a robot whose
control rate is faster than its planning). The NSA ingredients' effect is measurable one
by one: `warm_start` (NSA's nominal, or IKC's), `avoid` (the cost's null weight) and
`constrain` (every knot scaled into the actuators' limits, as the runner scales a command,
at its predicted state where the model's limits move with it: a joint nearing its stop;
off, the runner limits only what is sent).

The samples' perturbations are one fixed table drawn from `seed`, the same for every point
and every step: a plan depends on its point alone, so a sweep gives the same commands
chunked or not, on any number of threads. The batch of points and samples is planned at
once: the model and the cost run over all of them together.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from nsa.control.base import InputLimits
from nsa.control.ikc import IKC
from nsa.control.limits import into_limits
from nsa.control.nsa import NSA
from nsa.core.compiled import jit, kernel, scratch
from nsa.core.linalg import inner, matvec, pinv_mv


@jit
def null_part(J, lam, out):
    """out (n,) = P_N lambda = lambda - J J+ lambda: the part of lambda no input moves."""
    u, ju = scratch(J.shape[1]), scratch(J.shape[0])
    pinv_mv(J, lam, u)
    matvec(J, u, ju)
    for i in range(len(lam)):
        out[i] = lam[i] - ju[i]


@kernel("void(f8[:], f8[:, :], f8[:], f8, f8[:])", "(n),(n,m),(n),()->()")
def weighted_v(e, J, K, avoid, v):
    """V = (|lambda|^2 + avoid |P_N lambda|^2) / 2, lambda = K e, P_N = I - J J+: the
    error's value with its null-space part weighted 1 + avoid times."""
    n = J.shape[0]
    lam = scratch(n)
    total = 0.0
    for i in range(n):
        lam[i] = K[i] * e[i]
        total += lam[i] * lam[i]
    if avoid > 0.0:
        null = scratch(n)
        null_part(J, lam, null)
        for i in range(n):
            total += avoid * null[i] * null[i]
    v[0] = 0.5 * total


@jit
def counted_weights(weights, scored, judged):
    """(h, running, terminal, effort, null) of weights = (h, running, terminal, effort,
    avoid) as a plan's cost counts them: no null weight where the run is `scored` within
    the plan (nothing lies beyond it), no running term where it is also `judged` there
    (its error then is all it is judged by)."""
    h, running, terminal, effort, avoid = weights[0], weights[1], weights[2], weights[3], weights[4]
    null = avoid if scored == 0.0 else 0.0
    running = running if judged == 0.0 else 0.0
    return h, running, terminal, effort, null


@kernel(
    "void(f8[:, :], f8[:, :, :], f8[:, :], f8[:], f8[:], f8, f8, f8, f8[:])",
    "(k,n),(k,n,m),(h,m),(n),(w),(),(),()->()",
)
def plan_cost(E, Js, U, K, weights, end, scored, judged, cost):
    """C of one plan: errors E (H + 1, n) and J (H + 1, n, m) at its knots and its end,
    inputs U (H, m); weights = (h, running, terminal, effort, avoid). It counts the knots
    up to `end` (<= H). Where the run is `scored` there (nonzero: a jump's touchdown), the
    plan sees the whole rest of the run, so no V in it carries the null weight: the
    weight stands for what lies beyond the plan (docs/method.md, "A run scored before the
    window ends"), and nothing does. Where it is also `judged` there (nonzero: scored
    before the episode ends), E[end] is the error it is judged by, and the only one the
    cost counts: no running term (counted_weights)."""
    h, running, terminal, effort, null = counted_weights(weights, scored, judged)
    H = min(U.shape[0], int(end))
    v = scratch(1)
    total = 0.0
    for k in range(1, H + 1):
        weighted_v(E[k], Js[k], K, null, v)
        total += running * h * v[0]
    total += terminal * v[0]
    for k in range(H):
        for j in range(U.shape[1]):
            total += effort * h * 0.5 * U[k, j] * U[k, j]
    cost[0] = total


@kernel(
    "void(f8[:, :], f8[:, :, :], f8[:, :], f8[:], f8[:], f8, f8, f8, f8[:, :], f8[:, :])",
    "(k,n),(k,n,m),(h,m),(n),(w),(),(),()->(k,n),(h,m)",
)
def plan_residuals(E, Js, U, K, weights, end, scored, judged, rE, rU):
    """The residuals of plan_cost, C = (|rE|^2 + |rU|^2) / 2: rE[k] = sqrt(w_k) M lambda_k
    with w_k the weight plan_cost gives V_k (zero where it counts no V) and M = I +
    (sqrt(1 + avoid) - 1) P_N, so that |M lambda|^2 = |lambda|^2 + avoid |P_N lambda|^2
    (P_N is an orthogonal projector); rU[k] = sqrt(effort h) U[k] over the knots counted.
    The least-squares form of the cost, which a Gauss-Newton step (lm_steps) descends."""
    h, running, terminal, effort, weight = counted_weights(weights, scored, judged)
    stretch = np.sqrt(1.0 + weight) - 1.0
    n = Js.shape[1]
    H = min(U.shape[0], int(end))
    lam, null = scratch(n), scratch(n)
    rE[:] = 0.0
    rU[:] = 0.0
    for k in range(1, H + 1):
        w = np.sqrt(running * h + (terminal if k == H else 0.0))
        for i in range(n):
            lam[i] = K[i] * E[k, i]
        if weight > 0.0:
            null_part(Js[k], lam, null)
            for i in range(n):
                lam[i] += stretch * null[i]
        for i in range(n):
            rE[k, i] = w * lam[i]
    for k in range(H):
        for j in range(U.shape[1]):
            rU[k, j] = np.sqrt(effort * h) * U[k, j]


@kernel("void(f8[:, :], f8[:], f8[:], f8[:, :])", "(r,v),(r),(l)->(l,v)")
def lm_steps(D, r, damping, steps):
    """Levenberg-Marquardt's steps x (one per `damping` mu) for residuals r (R,) whose
    Jacobian in the plan's inputs is D (R, V): x = argmin |D x + r|^2 + mu |S x|^2, S the
    columns' lengths (Marquardt's scaling: each input in its own units), floored at 1e-6 of
    the longest so that an input with no effect (a knot past the scored end, one held at a
    limit) stays put rather than making the step singular. The least squares of the
    stacked [D; sqrt(mu) S] by pinv_mv. No step (zeros) where no input moves a residual,
    and where a residual or a derivative is not finite (a probe the model could not run):
    a step is then no plan to try."""
    R, V = D.shape
    S = scratch(V)
    longest, total = 0.0, inner(r, r)
    for j in range(V):
        S[j] = np.sqrt(inner(D[:, j], D[:, j]))
        longest = max(longest, S[j])
        total += S[j]  # NaN or inf wherever an entry is
    steps[:] = 0.0
    if not (longest > 0.0 and np.isfinite(total)):
        return
    A, b = scratch((R + V, V)), scratch(R + V)
    for i in range(R):
        b[i] = -r[i]
    for d in range(len(damping)):
        A[:R] = D
        A[R:] = 0.0
        b[R:] = 0.0
        for j in range(V):
            A[R + j, j] = np.sqrt(damping[d]) * max(S[j], 1e-6 * longest)
        pinv_mv(A, b, steps[d])


@functools.lru_cache(maxsize=16)
def perturbations(seed: int, iterations: int, samples: int, knots: int, m: int) -> np.ndarray:
    """The fixed table (iterations, samples, knots, m) of standard normal perturbations."""
    table = np.random.default_rng(seed).standard_normal((iterations, samples, knots, m))
    table.setflags(write=False)
    return table


def input_scale(limits: InputLimits | None, B: int, m: int) -> np.ndarray:
    """(B, m): half the interval each input may take alone (the others zero) within the
    limits; 1 where that is unbounded or empty."""
    if limits is None:
        return np.ones((B, m))
    G = limits.G
    lo, hi = (limits.lo - limits.c)[..., None], (limits.hi - limits.c)[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        top = np.where(G > 0, hi / G, np.where(G < 0, lo / G, np.inf)).min(axis=1)
        bottom = np.where(G > 0, lo / G, np.where(G < 0, hi / G, -np.inf)).max(axis=1)
        half = (top - bottom) / 2
    return np.where(np.isfinite(half) & (half > 0), half, 1.0)


def sample_scale(e, J, K, limits: InputLimits | None, plan_horizon: float) -> np.ndarray:
    """(B, m): the scale of each input's samples. It is the input that, alone, would move
    lambda = K e by its own length over the plan, |lambda| / (|K J_j| plan_horizon). Where
    that is more than half the input's admissible range (input_scale), the half range is
    used instead. The samples' size then follows the error, input by input."""
    lam = np.linalg.norm(e * K, axis=-1)[:, None]
    reach = np.linalg.norm(K[:, None] * J, axis=1) * plan_horizon  # (B, m)
    with np.errstate(divide="ignore", invalid="ignore"):
        cover = np.where(reach > 0, lam / reach, np.inf)
    return np.minimum(cover, input_scale(limits, *reach.shape))


def moved_on(plan: np.ndarray, age: np.ndarray, dt: float, h: float):
    """A plan (B, knots, m) whose first knot has run `age` (B,) s, `dt` s later: a copy
    whose first knot is dropped wherever a knot's time `h` has passed (the last then
    repeats), and the new ages."""
    plan, age = plan.copy(), age + dt
    while (due := age >= h * (1 - 1e-9)).any():
        plan[due] = np.concatenate([plan[due, 1:], plan[due, -1:]], axis=1)
        age[due] -= h
    return plan, age


REFINE_STEP = 1e-4  # of each input's half range: the forward differences' step
DAMPING = np.array([1e-3, 1e-2, 1e-1, 1.0])  # Levenberg-Marquardt's, tried side by side


@dataclass(frozen=True)
class Planning:
    """The planner's settings, shared by `mpc` and `nsa_mpc` (the module's docstring)."""

    plan_horizon: float = 1.0  # s
    knots: int = 5
    substeps: int = 2  # the model's Euler steps per knot
    tail: float = 2.0  # s: the base law's, after the plan, in whole knots
    samples: int = 16
    iterations: int = 2
    spread: float = 0.5
    shrink: float = 0.5
    running: float = 1.0
    terminal: float = 1.0
    effort: float = 0.0
    constrain: bool = True
    seed: int = 0
    refine: int = 0  # rounds that also take a Gauss-Newton step (0: sampling alone)
    replan: float = 0.0  # s between plans; in between, the last plan is followed (0: each command)

    predicts: ClassVar[bool] = True  # the runner passes the model (System.prediction)
    avoid_weight: ClassVar[float] = 0.0  # the cost's null weight: nsa_mpc's `avoid`

    def __post_init__(self):
        super().__post_init__()
        least = {"knots": 1, "substeps": 1, "samples": 1, "iterations": 0, "seed": 0, "refine": 0}
        for what, low in least.items():
            count = getattr(self, what)
            if isinstance(count, bool) or not isinstance(count, int) or count < low:
                raise ValueError(
                    f"{self.name}: {what} must be a whole number >= {low}, got {count!r}"
                )
        positive = {"plan_horizon": self.plan_horizon, "spread": self.spread}
        if (
            not all(0 < v < np.inf for v in positive.values())
            or not 0 < self.shrink <= 1
            or not 0 <= self.tail < np.inf
            or not 0 <= self.replan < np.inf
        ):
            raise ValueError(
                f"{self.name}: need plan_horizon > 0, spread > 0, 0 < shrink <= 1, "
                f"tail >= 0 and replan >= 0, got "
                f"{positive | {'shrink': self.shrink, 'tail': self.tail, 'replan': self.replan}}"
            )
        weights = (self.running, self.terminal, self.effort, self.avoid_weight)
        if not all(0 <= w < np.inf for w in weights):
            raise ValueError(f"{self.name}: the cost's weights must be >= 0 and finite")

    def nominal(self, e, J, f, limits) -> np.ndarray:
        """The base law's command u (B, m)."""
        raise NotImplementedError

    def command(self, e, J, f, limits=None, model=None):
        """The first input of the cheapest plan found, and per point whether the planner
        kept its nominal (the event `plan_kept_nominal`)."""
        if model is None:
            raise ValueError(f"{self.name} plans on a model of the plant (System.prediction)")
        last = model.memory.get(self.name)
        if last is not None and last[2] + model.period < self.replan * (1 - 1e-9):
            # not yet time to plan again: the last plan, moved on by the time since
            plan, age = moved_on(*last[:2], model.period, self.knot_time)
            model.memory[self.name] = (plan, age, last[2] + model.period)
            first = plan[:, :1]
            if self.constrain and limits is not None:  # within the limits as they are now
                first = into_limits(first, limits)
            return first[:, 0], {"plan_kept_nominal": np.zeros(len(e), dtype=bool)}
        plan, cost, kept = self._plan(e, J, f, limits, model)
        return plan[:, 0], {"plan_kept_nominal": kept}

    def plan(self, e, J, f, limits, model) -> tuple[np.ndarray, np.ndarray]:
        """The cheapest plan found (B, knots, m), each knot as the model ran it (within the
        limits at its predicted state), and its cost C (B,) on the model."""
        return self._plan(e, J, f, limits, model)[:2]

    def _plan(self, e, J, f, limits, model):
        B, n, m = *J.shape[:2], J.shape[-1]
        H, T = self.knots, self.tail_knots
        h = self.knot_time
        weights = np.array([h, self.running, self.terminal, self.effort, self.avoid_weight])
        K = np.asarray(self.K)
        # Where the model can tell when a run is scored (a jump's touchdown), the cost
        # stops at the knot that reaches it; where the run is judged there (scored before
        # its episode ends), the error then is all that counts.
        left = model.time_left()
        end, scored, judged = np.full(B, float(H + T)), np.zeros(B), np.zeros(B)
        if left is not None:
            reach = np.ceil(left / h - 1e-9)
            end, scored = np.clip(reach, 1.0, H + T), (reach <= H + T).astype(float)
            judged = scored * model.judged_at_score(left)
        scoring = (end[:, None], scored[:, None], judged[:, None])

        def limited(U, within=limits):
            """U (P, ..., m) scaled into the limits `within` of its P points, if constrained."""
            return into_limits(U, within) if self.constrain and within is not None else U

        def run(U, with_law=False, residuals=False):
            """The inputs (B, S, H + T, m) and cost (B, S) of S plans per point: the
            inputs U (B, S, H, m) over the knots, then the base law over the tail, each
            knot's input held over `substeps` Euler steps; `with_law` puts the base law's
            own plan first (the nominal: the law over the knots too), U (None: no other)
            after it. Where the model's limits move with its state, every input is scaled
            into those at its predicted state at each step, as the runner scales each
            command (U's first knot is within today's already). Each plan runs as it would
            alone: every step of the model, the law and the cost is a point's own."""
            U = np.zeros((B, 0, H, m)) if U is None else U
            law_alone = with_law and U.shape[1] == 0  # the nominal, no other plan
            if with_law:
                U = np.concatenate([np.zeros((B, 1, H, m)), U], axis=1)
            S = U.shape[1]
            # the rows (point-major) that follow the base law over the knots too
            law = (np.arange(B * S) % S == 0)[:, None] & with_law
            rows = np.repeat(np.arange(B), S)
            s = model.start(e, f, S)
            now = None if limits is None else limits.take(rows)
            ahead = now is not None and model.limits_vary
            E, Js, inputs = [], [], []
            for k in range(H + T):
                if k == 0:
                    ek, Jk, fk, lk = e[rows], J[rows], f[rows], now
                else:
                    ek, Jk, fk = model.error(s), model.jacobian(s), model.drift(s)
                    lk = model.limits(s, now) if ahead else now
                if k >= H or with_law:
                    by_law = limited(self.nominal(ek, Jk, fk, lk)[:, None], lk)[:, 0]
                if k >= H or law_alone:
                    u = by_law
                else:
                    u = U[:, :, k].reshape(B * S, m)
                    if ahead and k > 0:
                        u = limited(u[:, None], lk)[:, 0]
                    if with_law:
                        u = np.where(law, by_law, u)
                E.append(ek)
                Js.append(Jk)
                inputs.append(u)
                for sub in range(self.substeps):
                    Jsub, usub = Jk, u
                    if sub > 0:
                        Jsub = model.jacobian(s)
                        if ahead:  # a joint nearing its stop within the knot slows
                            usub = limited(u[:, None], model.limits(s, now))[:, 0]
                    s = model.advance(s, Jsub, usub, h / self.substeps)
            E.append(model.error(s))
            Js.append(model.jacobian(s))
            E = np.stack(E, axis=1).reshape(B, S, H + T + 1, n)
            Js = np.stack(Js, axis=1).reshape(B, S, H + T + 1, n, m)
            inputs = np.stack(inputs, axis=1).reshape(B, S, H + T, m)
            cost = plan_cost.batch(E, Js, inputs, K, weights, *scoring)
            if not residuals:
                return inputs, cost
            rE, rU = plan_residuals.batch(E, Js, inputs, K, weights, *scoring)
            return inputs, cost, np.concatenate([rE.reshape(B, S, -1), rU.reshape(B, S, -1)], -1)

        # The last command's plan, moved on by the time since, competes with the nominal:
        # a plan kept from command to command is followed, where a fresh draw at each one
        # would chatter. Its first knot is dropped once a knot's time has passed (the last
        # then repeats), so that no plan can put off its work for ever. `age` is the time
        # each point's plan has spent in its first knot. The two run side by side.
        last, last_age, _ = model.memory.get(self.name, (None, None, None))
        follows = last is not None and last.shape == (B, H, m)
        if follows:
            last, last_age = moved_on(last, last_age, model.period, h)
        ran, costs = run(limited(last[:, None]) if follows else None, with_law=True)
        best = ran[:, 0, :H].copy()
        best_cost = costs[:, 0].copy()
        best_cost[~np.isfinite(best_cost)] = np.inf  # any finite plan beats a broken one
        kept = np.ones(B, dtype=bool)  # where the nominal stays the plan
        age = np.zeros(B)

        def keep_cheapest(ran, costs) -> np.ndarray:
            """Make each point's cheapest of the plans `ran` (B, S, H + T, m), of `costs`
            (B, S), its best where it is cheaper than the best so far; where it was."""
            nonlocal best_cost
            pick = np.argmin(np.where(np.isfinite(costs), costs, np.inf), axis=1)
            cheapest = costs[np.arange(B), pick]
            better = cheapest < best_cost
            best[better] = ran[better, pick[better], :H]
            best_cost = np.where(better, cheapest, best_cost)
            kept[better] = False
            return better

        if follows:
            followed = keep_cheapest(ran[:, 1:], costs[:, 1:])
            age[followed] = last_age[followed]
        sigma = self.spread * sample_scale(e, J, K, limits, self.plan_horizon)[:, None, None]
        table = perturbations(self.seed, self.iterations, self.samples, H, m)
        # Gauss-Newton (`refine` rounds): a round also runs the best plan with each input
        # of each knot moved by `delta` (forward differences of the cost's residuals, the
        # first row the plan itself), and the next round tries the Levenberg-Marquardt steps
        # they give, at each damping, beside its samples: the steps add plans to the rounds,
        # and rounds only where there are more steps than sampling rounds to carry them.
        V = H * m
        if self.refine:
            probes = np.concatenate([np.zeros((1, H, m)), np.eye(V).reshape(V, H, m)])
            delta = REFINE_STEP * input_scale(limits, B, m)[:, None, None, :]  # (B, 1, 1, m)
        none = steps = np.zeros((B, 0, H, m))  # no plans
        for i in range(max(self.iterations, self.refine + 1 if self.refine else 0)):
            probing = i < self.refine
            plans = [
                best[:, None] + sigma * table[i] if i < self.iterations else none,
                steps,
                best[:, None] + delta * probes if probing else none,
            ]
            ran, costs, *residuals = run(limited(np.concatenate(plans, 1)), residuals=probing)
            if probing:  # d r / d U (B, V, R) of the inputs as the plan gives them, limited
                r = residuals[0][:, -(V + 1) :]
                D = (r[:, 1:] - r[:, :1]) / np.tile(delta[:, 0, 0], (1, H))[:, :, None]
                step = lm_steps.batch(np.ascontiguousarray(D.transpose(0, 2, 1)), r[:, 0], DAMPING)
                steps = best[:, None] + step.reshape(B, -1, H, m)
            else:
                steps = none
            keep_cheapest(ran, costs)
            sigma = sigma * self.shrink
        # samples keep their base's timing; the plan is new (0 s since it was made)
        model.memory[self.name] = (best.copy(), age, 0.0)
        return best, best_cost, kept

    @property
    def knot_time(self) -> float:
        return self.plan_horizon / self.knots

    @property
    def tail_knots(self) -> int:
        """The knots of the base law's tail, each of `knot_time`."""
        return round(self.tail / self.knot_time)


@dataclass(frozen=True)
class MPC(Planning, IKC):
    """Plain MPC: the planner from IKC's command (K, kK), with no null weight in its cost."""

    name = "mpc"

    def nominal(self, e, J, f, limits):
        return IKC.command(self, e, J, f, limits)


@dataclass(frozen=True)
class NSAMPC(Planning, NSA):
    """NSA-MPC: the planner from NSA's command (NSA's gains) with the null weight `avoid`
    in its cost; `warm_start = false` plans from IKC's command instead (K, kK)."""

    avoid: float = 100.0
    warm_start: bool = True

    name = "nsa_mpc"

    @property
    def avoid_weight(self) -> float:
        return self.avoid

    def nominal(self, e, J, f, limits):
        if self.warm_start:
            return NSA.command(self, e, J, f, limits)
        return IKC.command(self, e, J, f, limits)
