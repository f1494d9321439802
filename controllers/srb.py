"""Single-rigid-body (SRB) model of a legged robot: the model convex MPC, NMPC and iLQG share.

State (13): roll, pitch, yaw (ZYX Euler), CoM position (world), angular velocity (world), CoM
velocity (world), and gravity as a constant last state (so the dynamics are linear, not affine).
Input per foot: the ground-on-robot force (3), plus a moment (3) for flat feet. Parameters — mass,
body inertia, foot positions — come from the RobotSpec / compiled model, never from constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from locobench.envs.robots import RobotSpec
from scipy.linalg import expm

N_STATE = 13
GRAVITY = 9.81


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x with [v]x w = v x w."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_zyx(rpy: np.ndarray) -> np.ndarray:
    """Body -> world rotation for ZYX Euler angles (roll, pitch, yaw)."""
    r, p, y = rpy
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return rot_z(y) @ ry @ rx


def rotation_error(rot: np.ndarray, rot_des: np.ndarray) -> np.ndarray:
    """World-frame rotation vector from rot to rot_des for small errors (0.5 sum_i r_i x r_des_i,
    which is the vee of the skew part of rot_des rot^T: one 3x3 product instead of three crosses)."""
    m = rot_des @ rot.T
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


def rpy_from_rot(rot: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw) of a rotation matrix."""
    return np.array([math.atan2(rot[2, 1], rot[2, 2]), math.asin(max(-1.0, min(1.0, -rot[2, 0]))),
                     math.atan2(rot[1, 0], rot[0, 0])])


def euler_rate_matrix(rpy: np.ndarray) -> np.ndarray:
    """E with d(rpy)/dt = E @ omega_world (ZYX Euler angles)."""
    _, p, y = rpy
    cp, sp, cy, sy = math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy / cp, sy / cp, 0.0], [-sy, cy, 0.0], [cy * sp / cp, sy * sp / cp, 1.0]])


@dataclass(frozen=True)
class RigidBodyParams:
    """Mass (kg) and rotational inertia about the CoM in the base frame (kg m^2)."""

    mass: float
    inertia: np.ndarray

    @classmethod
    def from_spec(cls, spec: RobotSpec) -> RigidBodyParams:
        """The whole robot lumped into its base at the home pose (legs included)."""
        return cls(spec.total_mass, spec.composite_inertia_home.copy())


class SingleRigidBody:
    """SRB dynamics: nonlinear, and the yaw-linearised form of Di Carlo et al. (2018)."""

    def __init__(self, params: RigidBodyParams, n_feet: int, wrench_feet: bool = False):
        self.params = params
        self.n_feet = n_feet
        self.per_foot = 6 if wrench_feet else 3
        self.n_input = n_feet * self.per_foot
        self._inertia_inv = np.linalg.inv(params.inertia)

    def dynamics(self, x: np.ndarray, u: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """Nonlinear dx/dt. feet: (n_feet, 3) world foot positions; u: stacked inputs."""
        rpy, com, omega, vel = x[0:3], x[3:6], x[6:9], x[9:12]
        rot = rot_zyx(rpy)
        inertia_w = rot @ self.params.inertia @ rot.T
        force, torque = np.zeros(3), np.zeros(3)
        for i, w in enumerate(u.reshape(self.n_feet, self.per_foot)):
            force += w[:3]
            torque += np.cross(feet[i] - com, w[:3])
            if self.per_foot == 6:
                torque += w[3:]
        dx = np.zeros(N_STATE)
        dx[0:3] = euler_rate_matrix(rpy) @ omega
        dx[3:6] = vel
        dx[6:9] = np.linalg.solve(inertia_w, torque - np.cross(omega, inertia_w @ omega))
        dx[9:12] = force / self.params.mass
        dx[11] += x[12]  # gravity state (-g)
        return dx

    def jacobians(self, x: np.ndarray, u: np.ndarray, feet: np.ndarray,
                  eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """(df/dx, df/du) of the nonlinear dynamics at (x, u) by central differences: the full
        derivatives NMPC and iLQG linearise with (cheap at 13 states; no small-angle assumption)."""
        fx = np.stack([(self.dynamics(x + e, u, feet) - self.dynamics(x - e, u, feet)) / (2 * eps)
                       for e in np.eye(N_STATE) * eps], axis=1)
        fu = np.stack([(self.dynamics(x, u + e, feet) - self.dynamics(x, u - e, feet)) / (2 * eps)
                       for e in np.eye(self.n_input) * eps], axis=1)
        return fx, fu

    def linear_continuous(self, yaw: float, com: np.ndarray, feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the yaw-linearised dynamics: roll and pitch small, omega x I omega dropped,
        inertia rotated by yaw only (Di Carlo et al. 2018, eq. 16)."""
        rz = rot_z(yaw)
        inertia_inv_w = rz @ self._inertia_inv @ rz.T
        a = np.zeros((N_STATE, N_STATE))
        a[0:3, 6:9] = rz.T
        a[3:6, 9:12] = np.eye(3)
        a[11, 12] = 1.0
        b = np.zeros((N_STATE, self.n_input))
        for i in range(self.n_feet):
            col = i * self.per_foot
            b[6:9, col : col + 3] = inertia_inv_w @ skew(feet[i] - com)
            b[9:12, col : col + 3] = np.eye(3) / self.params.mass
            if self.per_foot == 6:
                b[6:9, col + 3 : col + 6] = inertia_inv_w
        return a, b

    def discrete_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Where discretize_exact(*linear_continuous(...)) can be nonzero, for any yaw, CoM and feet:
        (n, n) and (n, n_input) bool masks. The QPs keep only these entries in their fixed sparsity
        pattern (about a third of the dense blocks), so OSQP factors a smaller KKT system. Built from
        the absolute values of one generic linearisation, so no entry is lost to cancellation."""
        rng = np.random.default_rng(0)
        a, b = self.linear_continuous(float(rng.uniform(0.2, 1.2)), rng.normal(size=3),
                                      rng.normal(size=(self.n_feet, 3)))
        a, b = np.abs(a), np.abs(b)
        return (np.eye(len(a)) + a + a @ a) > 0, (b + a @ b) > 0

    @staticmethod
    def discretize_exact(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Zero-order hold for this model in closed form: A is nilpotent (A^3 = 0: omega -> angles,
        v -> p, g -> v_z -> p_z) and A^2 B = 0, so exp(A dt) = I + A dt + A^2 dt^2/2 and
        B_d = (I dt + A dt^2/2) B exactly, without a matrix exponential."""
        a2 = a @ a
        a_d = np.eye(len(a)) + a * dt + a2 * (dt * dt / 2)
        b_d = (b * dt) + a @ b * (dt * dt / 2)
        return a_d, b_d

    @staticmethod
    def discretize(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold discretisation by one matrix exponential."""
        n, m = b.shape
        block = np.zeros((n + m, n + m))
        block[:n, :n], block[:n, n:] = a * dt, b * dt
        e = expm(block)
        return e[:n, :n], e[:n, n:]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors, as np.cross computes it (the same products and differences), in
    floats at a fraction of its cost: np.cross on 3-vectors took 25 us a call here, every control tick."""
    (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def srb_state(rot: np.ndarray, com: np.ndarray, omega_world: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """The 13-vector from a pose, angular velocity (world) and CoM velocity (one array built from
    floats: the stack builds it every tick)."""
    return np.array([*rpy_from_rot(rot).tolist(), *com.tolist(), *omega_world.tolist(), *vel.tolist(), -GRAVITY])
