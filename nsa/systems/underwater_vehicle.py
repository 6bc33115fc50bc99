"""A REMUS 100 AUV in a current, `models/underwater_vehicle.xml`.

State x = (x, y, heading) of the hull's centre; input u = (surge speed through the water,
yaw rate). Kinematics with drift: xdot = f(x) + J(heading) u, J = [[cos, 0], [sin, 0],
[0, 1]] as for the unicycle, and f = (w(x, y), 0) the current at the vehicle, world frame.
The current acts in the simulation only through the hull's hydrodynamic forces, which the
plant applies before every step on the velocity through the water (Hull, the model's
published coefficients, nsa/systems/hydrodynamics.py).

The low-level loop (actuator_map) turns u into the two stern thrusts: a first-order speed
loop and a yaw-rate loop on what the vehicle's sensors give (a DVL's speed through the
water, an AHRS's yaw rate), each with its own model of the hydrodynamic force at that
speed fed forward (the nominal coefficients: never the plant's force, which no sensor
measures), so that controls = G u + c with a constant G and a state-dependent c. The
controller is given f either exactly (`drift = "known"`) or as an online estimate (`drift
= "estimated"`): a first-order observer on the difference between the measured ground
velocity (the DVL's bottom track) and J u, u the measured surge speed through the water
and yaw rate, fhat' = L (pdot - J u - fhat), which absorbs the sideslip too.

Current speed (m/s) and direction (deg, the way it flows) are setup components, so that a
grid sweeps them per simulation; the benchmark's [parameters] choose the kind of field.
"""

from __future__ import annotations

import math

import numpy as np

from nsa.core.errors import SpecError
from nsa.systems.base import Drawing, Observation, mujoco
from nsa.systems.hydrodynamics import Hull
from nsa.systems.planar import PlanarPose
from nsa.systems.vehicle_motion import (
    KINDS,
    UNIFORM,
    align_rows,
    before_step_rows,
    current_field,
    loop_drive_rows,
    observe_rows,
    push_rows,
    world_rows,
)

DRIFT_MODES = ("known", "estimated")
ARROW_GRID = 9  # current arrows across the longer side of a video's framed region
LOOP_WRENCH = {"surge": "surge force", "heave": "heave force", "yaw": "yaw moment"}
# Each loop's axis: its entry of the velocity (u, v, w, r) and of Hull.forces (X, Y, Z, N).
LOOP_AXIS = {"surge": 0, "heave": 2, "yaw": 3}
RATE_OF = ("surge_speed", "sway_speed", "heave_speed", "yaw_rate")  # (u, v, w, r)


class UnderwaterVehicle(PlanarPose):
    name = "underwater_vehicle"
    setup_names = ("current_speed", "current_direction")
    setup_angular = (False, True)
    input_names = ("surge_speed", "yaw_rate")
    drawing = Drawing("hull")
    required = {
        "body": ("hull",),
        "joint": ("surge", "sway", "yaw"),
        "geom": ("hull",),
        "actuator": ("thruster_left", "thruster_right"),
    }
    # observe and the inner loops read qpos and qvel only (the pose, the DVL's and the
    # AHRS's rates): no stage after the step, whose forward pass up to the velocity stage
    # cost as much again as the physics itself.
    observe_stage = int(mujoco.mjtStage.mjSTAGE_NONE)
    # The inner loops, in the order of the inputs: each holds the rate of the joint of its
    # name, through its row of the thrust allocation (_allocation).
    loops: tuple[str, ...] = ("surge", "yaw")
    # What the inner loops measure, (u, v[, w], r): a DVL's water track, an AHRS's gyro.
    rate_names = ("surge_speed", "sway_speed", "yaw_rate")
    rate_angular = (False, False, True)
    parameters = {
        "current": "uniform",  # KINDS
        "current_width": 2.0,  # m: shear width, vortex core radius
        "current_center": [0.0, 0.0],  # m: the vortex's centre
        "drift": "known",  # DRIFT_MODES: f given to the controller, or estimated online
        "observer_rate": 1.0,  # 1/s: L of the current observer
        "inner_time_constant": 0.2,  # s: of the speed and yaw-rate loops
    }

    @classmethod
    def check_params(cls, params: dict) -> dict:
        p = super().check_params(params)
        if p["current"] not in KINDS:
            raise SpecError(
                f"{cls.name}: current must be one of {', '.join(KINDS)}, got {p['current']!r}"
            )
        if p["drift"] not in DRIFT_MODES:
            raise SpecError(
                f"{cls.name}: drift must be one of {', '.join(DRIFT_MODES)}, got {p['drift']!r}"
            )
        for key in ("current_width", "observer_rate", "inner_time_constant"):
            v = p[key]
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not (math.isfinite(v) and v > 0)
            ):
                raise SpecError(f"{cls.name}: {key} must be a positive number, got {v!r}")
        c = p["current_center"]
        if not (
            isinstance(c, (list, tuple))
            and len(c) == 2
            and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in c
            )
        ):
            raise SpecError(f"{cls.name}: current_center must be two numbers [x, y], got {c!r}")
        return p

    def __init__(self, model=None, params=None):
        super().__init__(model, params)
        m = self.model
        joints = ("surge", "sway", *(k for k in self.loops if k == "heave"), "yaw")
        self._q = {j: int(m.joint(j).qposadr[0]) for j in joints}
        self._v = {j: int(m.joint(j).dofadr[0]) for j in joints}
        # the per-point code's addresses of (surge, sway, heave, yaw): -1 for no heave
        order = ("surge", "sway", "heave", "yaw")
        self._joints = np.array([self._q.get(j, -1) for j in order])
        self._dofs = np.array([self._v.get(j, -1) for j in order])
        self._loop_axes = np.array([LOOP_AXIS[k] for k in self.loops])
        self._rates = np.array([RATE_OF.index(name) for name in self.rate_names])
        self._jnt = [m.joint("surge").id, m.joint("sway").id]
        self._hull = m.body("hull").id
        self._heading = self.state_names.index("heading")
        # Inertia of each loop: rigid body plus the added mass in the armatures.
        mass, inertia = float(m.body_mass[self._hull]), float(m.body_inertia[self._hull, 2])
        self.inertias = {
            k: (inertia if k == "yaw" else mass) + float(m.dof_armature[self._v[k]])
            for k in self.loops
        }
        self.surge_mass, self.yaw_inertia = self.inertias["surge"], self.inertias["yaw"]
        A = self._allocation()
        if m.nu != len(self.loops) or abs(np.linalg.det(A)) < 1e-9:
            raise SpecError(
                f"{self.name}: need {len(self.loops)} thrusters that give "
                f"{', '.join(LOOP_WRENCH[k] for k in self.loops)}"
            )
        tau = float(self.params["inner_time_constant"])
        self._gain = np.array([self.inertias[k] for k in self.loops]) / tau
        self._thrusts = np.linalg.inv(A)  # (nu, k): (X, [Z,] N) -> thrusts
        self._G = self._thrusts * self._gain  # (nu, 2), constant
        self._G_rows = np.broadcast_to(self._G, (1, *self._G.shape))  # per simulation, read-only
        self.max_thrust = float(A[0] @ m.actuator_ctrlrange[:, 1])  # all forward, N
        # the controller's own model of the hull: the published, nominal coefficients
        self.hull = Hull.of(m)
        self._plant = self._added = None  # the simulations' own, from set_state
        # through still water on a straight course: X_uu u^2 = the largest forward thrust
        self.top_speed = math.sqrt(self.max_thrust / -float(self.hull.c["X_uu"]))
        self._kind = self.params["current"]
        self._width = float(self.params["current_width"])
        self._center = np.asarray(self.params["current_center"], dtype=float)
        self._shape = np.array([self._width, *self._center])
        self._water_set = None  # the current of the simulations set last (_water)
        self._batch = None  # the Batch whose joint axes this system drives

    def _allocation(self) -> np.ndarray:
        """A (k, nu): thrusts to the loops' forces and moments. Thrust T_i (gear direction
        g in the hull frame, at site (x, y)) gives surge force g_x T, heave force g_z T and
        yaw moment (x g_y - y g_x) T."""
        m = self.model
        A = np.zeros((len(self.loops), m.nu))
        for i in range(m.nu):
            if m.actuator_trntype[i] != mujoco.mjtTrn.mjTRN_SITE:
                raise SpecError(
                    f"{self.name}: actuator {m.actuator(i).name} must act at a site (a thruster)"
                )
            x, y = m.site_pos[m.actuator_trnid[i, 0], :2]
            g = m.actuator_gear[i, :3]
            row = {"surge": g[0], "heave": g[2], "yaw": x * g[1] - y * g[0]}
            A[:, i] = [row[k] for k in self.loops]
        return A

    # ---- the current -------------------------------------------------------------------
    def _water(self, B: int) -> tuple:
        """The current of B simulations as the per-point code reads it (its `water`,
        nsa.systems.vehicle_motion): of the simulations set last, or still water where B
        is another count."""
        if self._water_set is None or len(self._water_set[1]) != B:
            zeros = np.zeros(B)
            return (UNIFORM, np.zeros((B, 2)), zeros, zeros, self._shape)
        return self._water_set

    def drift_at_target(self, x0, target):
        x0 = np.atleast_2d(x0)
        if x0.shape[1] < len(self.initial_names):
            return None
        f = np.zeros((len(x0), self.n))
        f[:, :2] = current_field(
            self._kind,
            np.broadcast_to(target[:2], (len(x0), 2)),
            x0[:, self.n],
            x0[:, self.n + 1],
            self._width,
            self._center,
        )
        return f

    def unreachable(self, x0, target):
        """A current at the target beyond the top speed; else the base class's reason, a
        current with a part across the target heading."""
        reasons = super().unreachable(x0, target)
        f = self.drift_at_target(x0, target)
        if f is None:
            return reasons
        exceeds = np.linalg.norm(f[:, :2], axis=-1) > self.top_speed
        return np.where(exceeds, "current exceeds thrust", reasons).astype(object)

    # ---- state ---------------------------------------------------------------------------
    # In a Batch the slides' world axes are (cos a, sin a) and (-sin a, cos a), a per
    # simulation the heading at the last turn; self._ca, self._sa hold cos a, sin a, so that
    # every read below is a few products, with no derived field (which may describe an
    # earlier state) entering the pose. One MjData keeps the model's world-aligned axes.
    def _axes(self, sim) -> tuple[np.ndarray, np.ndarray]:
        return (self._ca, self._sa) if sim is self._batch else (np.ones(1), np.zeros(1))

    def _world(self, sim, z: np.ndarray, surge: int, sway: int) -> np.ndarray:
        """(B, 2) world vector of the slide components z[:, surge], z[:, sway]."""
        c, s = self._axes(sim)
        out = np.empty((len(z), 2))
        world_rows(z, surge, sway, c, s, out)
        return out

    def _position(self, sim) -> np.ndarray:
        """p (B, 2): the hull's centre, the slides' displacements along their axes."""
        return self._world(sim, sim.qpos, self._q["surge"], self._q["sway"])

    def _ground_velocity(self, sim) -> np.ndarray:
        """pdot (B, 2) from the two slides and their world axes."""
        return self._world(sim, sim.qvel, self._v["surge"], self._v["sway"])

    def observe(self, sim) -> Observation:
        qpos = sim.qpos
        B, n = len(qpos), self.n
        x, J, f = np.empty((B, n)), np.empty((B, n, n - 1)), np.empty((B, n))
        estimated = self.params["drift"] == "estimated" and self._batch is sim
        estimate = self._estimate if estimated else np.empty((0, 2))
        observe_rows(qpos, self._joints, *self._axes(sim), self._water(B), estimate, x, J, f)
        return Observation(x, J, f)

    def actuator_map(self, sim, noise=None):
        """Speed and yaw-rate loops: (X, N) = K (u - measured) - (the hull's force and
        moment at the measured velocity, by the controller's own model), K = (surge mass,
        yaw inertia) / tau, so that each rate follows its command with time constant tau;
        thrusts = A^-1 (X, N). The thrusters' lag (0.1 s) is left to the feedback. The
        measured velocity is the true one plus the sensors' `noise` (rate_names), if any."""
        qpos, qvel = sim.qpos, sim.qvel
        B = len(qpos)
        drive = np.empty((B, len(self.loops)))
        loop_drive_rows(
            qpos,
            qvel,
            self._joints,
            self._dofs,
            *self._axes(sim),
            self._water(B),
            self.hull.rows,
            self._gain,
            self._loop_axes,
            np.empty((0, 0)) if noise is None else np.ascontiguousarray(noise, dtype=float),
            self._rates,
            drive,
        )
        if len(self._G_rows) != B:
            self._G_rows = np.broadcast_to(self._G, (B, *self._G.shape))
        return self._G_rows, drive @ self._thrusts.T

    def set_state(self, sim, x0: np.ndarray) -> None:
        x0 = np.atleast_2d(x0)
        B = len(x0)
        q, v = sim.qpos, sim.qvel
        psi = np.ascontiguousarray(x0[:, self._heading], dtype=float)
        if x0.shape[1] == len(self.initial_names):
            speed, direction = x0[:, self.n].copy(), x0[:, self.n + 1].copy()
        else:
            speed = direction = np.zeros(B)
        kind = KINDS.index(self._kind)
        if kind == UNIFORM:  # the same everywhere: computed here, once
            uniform = current_field("uniform", np.zeros((B, 2)), speed, direction, 1.0, (0, 0))
        else:
            uniform = np.zeros((B, 2))  # not read
        self._water_set = (kind, uniform, speed, direction, self._shape)
        # the plant's coefficients and added mass: each simulation's own where swept
        expanded = getattr(sim, "expanded", lambda field: None)
        self._plant = Hull.of(self.model, expanded("numeric_data"))
        armature = expanded("dof_armature")
        dofs = [self._v["surge"], self._v["sway"]]
        added = self.model.dof_armature[dofs] if armature is None else armature[:, dofs]
        self._added = np.ascontiguousarray(added, dtype=float).reshape(-1, 2)
        if hasattr(sim, "expand"):  # a Batch: its own joint axes per simulation
            self._batch = sim
            axis = sim.expand("jnt_axis")
            self._axis_surge, self._axis_sway = axis[:, self._jnt[0]], axis[:, self._jnt[1]]
            self._estimate = np.zeros((B, 2))  # the current is unknown at the start
            self._ca, self._sa = np.empty(B), np.empty(B)
            align_rows(psi, self._ca, self._sa, self._axis_surge, self._axis_sway)
            q[:, self._q["surge"]] = self._ca * x0[:, 0] + self._sa * x0[:, 1]
            q[:, self._q["sway"]] = -self._sa * x0[:, 0] + self._ca * x0[:, 1]
        else:  # one MjData: the model's world-aligned axes
            q[:, self._q["surge"]], q[:, self._q["sway"]] = x0[:, 0], x0[:, 1]
        q[:, self._q["yaw"]] = psi
        self._set_other(q, x0)
        v[:, list(self._v.values())] = 0.0

    def _set_other(self, q: np.ndarray, x0: np.ndarray) -> None:
        """Set the joints of x0's components beyond (x, y, heading): none here."""

    def before_step(self, sim) -> None:
        """Update the observer, turn the slides to the heading (the added mass acts along
        the hull's axes), apply the hull's hydrodynamic forces at the true velocity through
        the water, by the simulations' own coefficients, as generalized forces on the slides
        and the hinge for the coming step. Positions and velocities are re-expressed, not
        changed: turning the axes by d = psi - a rotates the slide components by -d. One
        MjData keeps its world-aligned axes and gets the forces.

        The armatures give the added mass's inertia in the slides' axes, which are frozen
        during a step, M_A (nudot + omega x nu); Kirchhoff's added-mass force is M_A nudot
        + C_A(nu) nu, whose C_A part is in the coefficients (X_vr, Y_ur, N_uv); the
        difference, M_A (omega x nu) = (-A11 r v, A22 r u), is given back here
        (vehicle_motion._push). With a uniform, steady current all of it holds for the
        velocity through the water, as in Fossen's (2021) model of a vehicle in a current; a
        current that varies in space adds terms of its gradient, left out."""
        qpos, qvel, qfrc = sim.qpos, sim.qvel, sim.qfrc_applied
        water, plant = self._water(len(qpos)), self._plant.rows
        if sim is not self._batch:
            c, s = self._axes(sim)
            push_rows(qpos, qvel, qfrc, self._joints, self._dofs, c, s, water, plant, self._added)
            return
        estimated = self.params["drift"] == "estimated"
        before_step_rows(
            qpos,
            qvel,
            qfrc,
            self._joints,
            self._dofs,
            self._ca,
            self._sa,
            self._axis_surge,
            self._axis_sway,
            water,
            plant,
            self._added,
            self._estimate if estimated else np.empty((0, 2)),
            self.dt * self.params["observer_rate"],
        )

    # ---- videos --------------------------------------------------------------------------
    def render_qpos(self, sim) -> np.ndarray:
        """The slides in the model's own (world-aligned) axes: x, y of the hull's centre."""
        q = np.array(sim.qpos)
        q[:, [self._q["surge"], self._q["sway"]]] = self._position(sim)
        return q

    def video_arrows(self, x0, lo, hi):
        """The current on a grid over the framed region, at the hull's depth: each arrow
        scaled so that the fastest spans 0.8 of a grid cell. None in still water."""
        x0 = np.asarray(x0, dtype=float)
        if x0.shape[-1] != len(self.initial_names) or x0[self.n] == 0:
            return None
        span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0))
        step = span / (ARROW_GRID - 1)
        gx = np.arange(lo[0] - step, hi[0] + 1.5 * step, step)
        gy = np.arange(lo[1] - step, hi[1] + 1.5 * step, step)
        p = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2)
        w = current_field(
            self._kind,
            p,
            np.full(len(p), x0[self.n]),
            np.full(len(p), x0[self.n + 1]),
            self._width,
            self._center,
        )
        # the longest arrow spans most of a grid cell, whatever the current's speed
        w = w * (0.8 * step / max(float(np.linalg.norm(w, axis=-1).max()), 1e-12))
        keep = np.linalg.norm(w, axis=-1) > 0.05 * step  # no dots where the water is still
        z = np.full((keep.sum(), 1), float(lo[2]))
        tail = np.c_[p[keep] - w[keep] / 2, z]
        return np.stack([tail, tail + np.c_[w[keep], np.zeros_like(z)]], axis=1)

    def check_state(self, x, what):
        super().check_state(x, what)
        if x.shape[-1] == len(self.initial_names) and (x[..., self.n] < 0).any():
            raise SpecError(f"{self.name}: current_speed must be >= 0 in every {what}")
