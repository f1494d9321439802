"""The single-rigid-body (centroidal) model written once in CasADi, with exact Jacobians.

The numpy model in controllers/srb.py serves convex MPC, which linearises about yaw in closed form.
NMPC's real-time iteration and iLQG need the full nonlinear step and its derivatives at every node
of every solve; central differences of the numpy model cost 7.8 ms per point (80 ms per horizon).
Here the same dynamics are a CasADi expression graph, so the discrete step and its Jacobians come
from algorithmic differentiation, evaluated in CasADi's C virtual machine.

State (12): roll, pitch, yaw (ZYX Euler), CoM position (world), angular velocity (world), CoM
velocity (world): the numpy model's first 12, with gravity a constant here (the numpy model carries
it as a 13th state to stay linear). Input per foot: ground-on-robot force (3), plus a moment (3) for
flat feet. Parameters: the foot positions (world, n_feet x 3), which the stepping layer plans.

    d(rpy)/dt = E(rpy) omega,  dc/dt = v,
    d(omega)/dt = I_w^-1 (sum (p_i - c) x f_i + m_i - omega x I_w omega),  I_w = R I R^T,
    dv/dt = sum f_i / m + g.

The discrete step is one RK4 step of length dt with the inputs held (zero-order hold).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from locobench.controllers.srb import GRAVITY, RigidBodyParams

N_CENTROIDAL = 12


def rot_zyx(rpy: ca.SX) -> ca.SX:
    r, p, y = rpy[0], rpy[1], rpy[2]
    cr, sr, cp, sp, cy, sy = ca.cos(r), ca.sin(r), ca.cos(p), ca.sin(p), ca.cos(y), ca.sin(y)
    rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cr, -sr), ca.horzcat(0, sr, cr))
    ry = ca.vertcat(ca.horzcat(cp, 0, sp), ca.horzcat(0, 1, 0), ca.horzcat(-sp, 0, cp))
    rz = ca.vertcat(ca.horzcat(cy, -sy, 0), ca.horzcat(sy, cy, 0), ca.horzcat(0, 0, 1))
    return rz @ ry @ rx


def _euler_rate_matrix(rpy: ca.SX) -> ca.SX:
    """E with d(rpy)/dt = E omega_world (ZYX), as controllers/srb.py's euler_rate_matrix."""
    p, y = rpy[1], rpy[2]
    cp, sp, cy, sy = ca.cos(p), ca.sin(p), ca.cos(y), ca.sin(y)
    return ca.vertcat(ca.horzcat(cy / cp, sy / cp, 0), ca.horzcat(-sy, cy, 0),
                      ca.horzcat(cy * sp / cp, sy * sp / cp, 1))


class CentroidalModel:
    """`dynamics(x, u, feet)`, `step(x, u, feet, dt)` and `step_jacobians(x, u, feet, dt)` as
    CasADi functions built once per robot; `feet` is (n_feet, 3), u the stacked foot inputs."""

    def __init__(self, params: RigidBodyParams, n_feet: int, wrench_feet: bool = False, jit: bool = False):
        self.params = params
        self.n_feet = n_feet
        self.per_foot = 6 if wrench_feet else 3
        self.n_state = N_CENTROIDAL
        self.n_input = n_feet * self.per_foot
        x = ca.SX.sym("x", N_CENTROIDAL)
        u = ca.SX.sym("u", self.n_input)
        feet = ca.SX.sym("feet", 3 * n_feet)
        dt = ca.SX.sym("dt")
        xdot = self._expression(x, u, feet)
        self.dynamics_fn = ca.Function("centroidal_dynamics", [x, u, feet], [xdot], ["x", "u", "feet"], ["xdot"])
        x_next = self._rk4(x, u, feet, dt)
        self.step_fn = ca.Function("centroidal_step", [x, u, feet, dt], [x_next], ["x", "u", "feet", "dt"], ["x_next"])
        opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"]}} if jit else {}
        self.step_jacobians_fn = ca.Function(
            "centroidal_step_jacobians", [x, u, feet, dt],
            [x_next, ca.jacobian(x_next, x), ca.jacobian(x_next, u)],
            ["x", "u", "feet", "dt"], ["x_next", "A", "B"], opts)

    # ---- the model ----------------------------------------------------------------------------
    def _expression(self, x: ca.SX, u: ca.SX, feet: ca.SX) -> ca.SX:
        rpy, com, omega, vel = x[0:3], x[3:6], x[6:9], x[9:12]
        rot = rot_zyx(rpy)
        inertia = ca.DM(self.params.inertia)
        inertia_inv = ca.DM(np.linalg.inv(self.params.inertia))
        inertia_w = rot @ inertia @ rot.T
        force, torque = ca.SX.zeros(3), ca.SX.zeros(3)
        for i in range(self.n_feet):
            w = u[i * self.per_foot : (i + 1) * self.per_foot]
            force += w[0:3]
            torque += ca.cross(feet[3 * i : 3 * i + 3] - com, w[0:3])
            if self.per_foot == 6:
                torque += w[3:6]
        omega_dot = rot @ inertia_inv @ rot.T @ (torque - ca.cross(omega, inertia_w @ omega))
        vel_dot = force / self.params.mass + ca.DM([0.0, 0.0, -GRAVITY])
        return ca.vertcat(_euler_rate_matrix(rpy) @ omega, vel, omega_dot, vel_dot)

    def _rk4(self, x: ca.SX, u: ca.SX, feet: ca.SX, dt: ca.SX) -> ca.SX:
        k1 = self._expression(x, u, feet)
        k2 = self._expression(x + dt / 2 * k1, u, feet)
        k3 = self._expression(x + dt / 2 * k2, u, feet)
        k4 = self._expression(x + dt * k3, u, feet)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    # ---- numpy in, numpy out ------------------------------------------------------------------
    def _args(self, x: np.ndarray, u: np.ndarray, feet: np.ndarray) -> tuple[np.ndarray, ...]:
        x, u, feet = (np.asarray(a, dtype=np.float64) for a in (x, u, feet))
        if x.shape != (N_CENTROIDAL,):
            raise ValueError(f"centroidal state must have shape ({N_CENTROIDAL},), got {x.shape}")
        if u.size != self.n_input:
            raise ValueError(f"centroidal input must have {self.n_input} entries, got {u.size}")
        if feet.shape != (self.n_feet, 3):
            raise ValueError(f"feet must have shape ({self.n_feet}, 3), got {feet.shape}")
        return x, u.ravel(), feet.ravel()

    def dynamics(self, x: np.ndarray, u: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """dx/dt (12,)."""
        return np.asarray(self.dynamics_fn(*self._args(x, u, feet))).ravel()

    def step(self, x: np.ndarray, u: np.ndarray, feet: np.ndarray, dt: float) -> np.ndarray:
        """The state dt later (one RK4 step, inputs held)."""
        return np.asarray(self.step_fn(*self._args(x, u, feet), dt)).ravel()

    def step_jacobians(self, x: np.ndarray, u: np.ndarray, feet: np.ndarray,
                       dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x_next, A = d x_next / dx, B = d x_next / du) of the RK4 step, exact."""
        x_next, a, b = self.step_jacobians_fn(*self._args(x, u, feet), dt)
        return np.asarray(x_next).ravel(), np.asarray(a), np.asarray(b)
