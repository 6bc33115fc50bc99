"""The compiled limiter (nsa/control/limits.py) against the same maths written out in numpy, bit
for bit: NaN, infinities, one-way ranges and signed zeros included. The numpy below is the
limiter as the runner had it before the loop was compiled; its results are the committed
ones, so the kernel must reproduce them exactly, not to a tolerance."""

import numpy as np
import pytest

from nsa.control.limits import actuator_commands, at_bound, limit_controls, limit_with_drift


def numpy_limit_controls(ctrl, ctrlrange):
    lo, hi = ctrlrange[..., 0], ctrlrange[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        up, down = ctrl > 0, ctrl < 0
        last = np.where(up, hi / ctrl, np.where(down, lo / ctrl, np.inf))
        first = np.where(up, lo / ctrl, np.where(down, hi / ctrl, -np.inf))
        reachable = (last > 0) & (first <= 1)
        scale = np.minimum(1.0, np.where(reachable, last, np.inf).min(axis=-1))
    out = np.clip(ctrl * scale[:, None], lo, hi)
    return out, (scale < 1.0) | (out != ctrl).any(axis=-1)


def numpy_limit_with_drift(ctrl, held, ctrlrange, keep):
    lo, hi = ctrlrange[..., 0], ctrlrange[..., 1]
    b = ctrl - held
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(b > 0, (hi - held) / b, np.where(b < 0, (lo - held) / b, np.inf))
        room = np.minimum.reduce(room, axis=-1, initial=np.inf)
        scale = np.clip(room, 0.0, 1.0)
        out = held + scale[:, None] * b
    fits = ((held >= lo) & (held <= hi)).all(axis=-1) & keep
    whole, whole_changed = numpy_limit_controls(ctrl, ctrlrange)
    return np.where(fits[:, None], out, whole), np.where(fits, scale < 1.0, whole_changed)


def random_case(rng, B=4000, nu=3):
    """Commands with NaN, inf and zeros, bounds one-way, offset, unlimited or a point."""
    x = rng.normal(0.0, 3.0, (B, nu))
    x[rng.random((B, nu)) < 0.03] = np.nan
    x[rng.random((B, nu)) < 0.03] = np.inf
    x[rng.random((B, nu)) < 0.03] = -np.inf
    x[rng.random((B, nu)) < 0.05] = 0.0
    x[rng.random((B, nu)) < 0.05] = -0.0
    lo = rng.choice([-1.0, 0.0, -0.0, 0.5, -np.inf], (B, nu))
    width = rng.choice([2.0, 0.0, 1.0, np.inf], (B, nu))
    hi = np.where(np.isinf(lo), np.inf, lo + np.where(np.isinf(lo), 0.0, width))
    held = rng.normal(0.0, 1.0, (B, nu))
    held[rng.random((B, nu)) < 0.03] = np.nan
    return x, np.stack([lo, hi], axis=-1), held


def assert_same_bits(a, b):
    assert a.shape == b.shape
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    assert same.all(), f"{(~same).sum()} entries differ"
    numbers = ~np.isnan(a)
    assert (np.signbit(a[numbers]) == np.signbit(b[numbers])).all(), "a zero's sign differs"


@pytest.mark.parametrize("seed", range(4))
def test_the_kernel_computes_numpys_bits(seed):
    rng = np.random.default_rng(seed)
    x, ranges, held = random_case(rng)
    keep = rng.random(len(x)) < 0.7
    inside = ((x >= ranges[..., 0]) & (x <= ranges[..., 1])).all(axis=-1)

    out, changed = limit_controls(x, ranges)
    ref, ref_changed = numpy_limit_controls(x, ranges)
    assert_same_bits(out, np.where(inside[:, None], x, ref))
    np.testing.assert_array_equal(changed, ref_changed & ~inside)

    out, changed = limit_with_drift(x, held, ranges, keep)
    ref, ref_changed = numpy_limit_with_drift(x, held, ranges, keep)
    assert_same_bits(out, np.where(inside[:, None], x, ref))  # in range: left as it is
    np.testing.assert_array_equal(changed, ref_changed & ~inside)


def test_a_command_in_range_is_left_bit_for_bit():
    """a + 1 * (x - a) need not be x: a command in range must not pass through it."""
    x = np.array([[0.1 + 0.2, 0.7]])
    held = np.array([[0.3, -0.2]])
    out, changed = limit_with_drift(x, held, np.array([[-1.0, 1.0], [-1.0, 1.0]]))
    assert_same_bits(out, x)
    assert not changed.any()


def test_actuator_commands_keep_the_drift_part_where_it_fits():
    """With drift f the command keeps its feed-forward -J+ f and scales the feedback; one
    shared bound (nu, 2) serves every point, as the runner passes it."""
    J = np.array([[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]] * 2)
    G, c = np.broadcast_to(np.eye(2), (2, 2, 2)), np.zeros((2, 2))
    f = np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]])
    ranges = np.array([[-1.0, 1.0], [-1.0, 1.0]])
    u = np.array([[-4.5, 4.0], [-4.5, 4.0]])
    out = actuator_commands(G, u, c, ranges, "scale", J, f)[0]
    np.testing.assert_allclose(out[0], [-0.5 - 4.0 / 8, 4.0 / 8])  # a = (-0.5, 0), s = 1/8
    np.testing.assert_allclose(out[1], [-1.0, 4.0 / 4.5])  # a = 0: the feedback scaled


@pytest.mark.parametrize("limiting", ["scale", "clip"])
def test_actuator_commands_are_the_limiter_in_one_loop(limiting):
    """The runner's one call per command: G u + c limited (clipped as np.clip clips, or as
    limit_with_drift scales keeping c where there is no drift), zeroed where stopped or
    not finite, and flagged where a control sits at its bound: exactly the steps it
    fuses, NaN, infinities and one-way ranges included. Values, not zeros' signs: G u + c
    is summed here as the loop sums it, and np.clip's choice between +0 and -0 bounds
    is its own on each CPU's vector path."""
    rng = np.random.default_rng(3)
    x, ranges, offset = random_case(rng, B=3000, nu=3)
    G = rng.normal(0.0, 1.0, (3000, 3, 2))
    u = x[:, :2]
    c = np.where(np.isnan(offset), 0.0, offset)
    J, f = np.ones((3000, 3, 2)), np.zeros((3000, 3))
    stopped = rng.random(3000) < 0.1
    out, saturated, finite = actuator_commands(G, u, c, ranges, limiting, J, f, stopped)
    with np.errstate(invalid="ignore"):  # inf - inf: NaN, as in the loop
        # no einsum: its sums may fuse multiply and add on some CPUs
        ctrl = (G[:, :, 0] * u[:, None, 0] + G[:, :, 1] * u[:, None, 1]) + c
    if limiting == "clip":
        ref = np.clip(ctrl, ranges[..., 0], ranges[..., 1])
    else:
        ref = limit_with_drift(ctrl, c, ranges)[0]
    assert (finite == np.isfinite(ref).all(axis=-1)).all()
    ref[stopped | ~finite] = 0.0
    np.testing.assert_array_equal(out, ref)  # NaN where NaN (none survive the zeroing)
    assert (saturated == at_bound(ref, ranges)).all()
    assert (~finite).any() and (finite & ~stopped).any() and saturated.any()
