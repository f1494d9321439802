"""`stand`: PD to the home pose plus floating-base gravity compensation.

The baseline that proves a model is sound. The feed-forward torque is the static solution for the
current pose with every foot on the ground: contact forces (and, for flat feet, moments) that carry
the robot's weight are found by least squares from the base rows of the equations of motion, and the
joint torques follow from the joint rows: tau = g_joints - J_c,joints^T f.
"""

from __future__ import annotations

import mujoco
import numpy as np
from locobench.controllers.base import ControllerStats, Timer
from locobench.controllers.options import check
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState


class StandController:
    name = "stand"
    uses_terrain_map = False  # joint PD only

    def __init__(self, control_dt: float = 0.02, kp_scale: float = 1.0, kd_scale: float = 1.0,
                 gravity_comp: bool = True):
        check("stand", "control_dt", control_dt, 0.0, 1.0, low_open=True)
        check("stand", "kp_scale", kp_scale, 0.0, 100.0)
        check("stand", "kd_scale", kd_scale, 0.0, 100.0)
        self.control_dt = float(control_dt)
        self.kp_scale, self.kd_scale, self.gravity_comp = float(kp_scale), float(kd_scale), bool(gravity_comp)
        self.stats = ControllerStats()
        self._spec: RobotSpec | None = None

    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        self._spec = spec
        self._model = spec.model
        self._data = mujoco.MjData(self._model)
        nv = self._model.nv
        rows = 6 if spec.foot_type == "flat" else 3
        self._jac = np.zeros((spec.n_legs, rows, nv))
        self._kp = np.asarray(spec.kp) * self.kp_scale
        self._kd = np.asarray(spec.kd) * self.kd_scale
        self.stats.clear()

    def act(self, state: RobotState, command: Command) -> JointCommand:
        if self._spec is None:
            raise RuntimeError("stand: call reset() before act()")
        with Timer(self.stats.act_ms):
            spec = self._spec
            tau = self._gravity_torques(state) if self.gravity_comp else np.zeros(spec.n_joints)
            return JointCommand(spec.q_home.copy(), np.zeros(spec.n_joints), self._kp, self._kd, tau)

    def _gravity_torques(self, state: RobotState) -> np.ndarray:
        spec, m, d = self._spec, self._model, self._data
        d.qpos[0:3], d.qpos[3:7] = state.base_pos, state.base_quat
        d.qpos[spec.qpos_idx] = state.q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)  # qfrc_bias is now the generalised gravity force
        flat = self._jac.shape[1] == 6
        for k, site in enumerate(spec.foot_site_ids):
            jacp, jacr = self._jac[k, :3], self._jac[k, 3:] if flat else None
            mujoco.mj_jacSite(m, d, jacp, jacr, site)
        jc = self._jac.reshape(-1, m.nv)  # stacked contact Jacobians (forces then moments per foot)
        base = slice(0, 6)
        f, *_ = np.linalg.lstsq(jc[:, base].T, d.qfrc_bias[base], rcond=None)
        dofs = spec.dof_idx
        return d.qfrc_bias[dofs] - jc[:, dofs].T @ f


def stand_controller(spec: RobotSpec, **options) -> StandController:
    """The registry's factory: stand takes no robot at construction (reset gives it one)."""
    return StandController(**options)
