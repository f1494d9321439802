"""The joint motors: MuJoCo `dcmotor` actuators with the JointCommand PD law in their controller.

Each joint's motor in the MJCF is a `<dcmotor input="pos vel ff">` whose `nominal` is (voltage,
stall torque, no-load speed) and whose controller's `Vmax` is that voltage. The motor then
delivers the commanded torque kp (q_des - q) + kd (dq_des - dq) + tau_ff exactly until one of two
limits is reached:
- the current limit (`saturation`): |tau| <= tau_max;
- the voltage limit: the back-EMF leaves tau within (K/R)(+-Vmax - K dq), i.e. full torque at rest
  falling linearly to zero at the rated (no-load) speed, and braking only above it.
Both run in MuJoCo's C step, so no Python sits between physics steps.

The parameter layout of a dcmotor in `actuator_gainprm` is (R, K, -, -, kp, ki, kd, Vmax, ...).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

INPUTS = 3  # controls per motor: q_des, dq_des, tau_ff (MuJoCo's input signature "pos vel ff")
R, K, KP, KD, VMAX = 0, 1, 4, 6, 7  # columns of actuator_gainprm
_POS_VEL_FF = int(mujoco.mjtCtrlInput.mjINPUT_POS | mujoco.mjtCtrlInput.mjINPUT_VEL | mujoco.mjtCtrlInput.mjINPUT_FF)


def check_motor(model: mujoco.MjModel, actuator: int) -> str | None:
    """Why this actuator cannot carry a JointCommand, or None if it can."""
    if model.actuator_gaintype[actuator] != mujoco.mjtGain.mjGAIN_DCMOTOR:
        return "is not a dcmotor"
    if model.actuator_ctrlspec[actuator] != _POS_VEL_FF or model.actuator_ctrlnum[actuator] != INPUTS:
        return 'needs input="pos vel ff"'
    if model.actuator_actnum[actuator]:
        return "has internal state (inductance, integrator, thermal or LuGre): not supported"
    if not model.actuator_forcelimited[actuator]:
        return "needs a saturation torque (its current limit)"
    if model.actuator_gainprm[actuator, VMAX] <= 0:
        return "needs a controller Vmax (its voltage limit, which gives the torque-speed envelope)"
    if model.actuator_ctrllimited[actuator]:
        return "has a ctrlrange: its inputs are q_des, dq_des and tau_ff, which must not be clipped"
    if model.actuator_ctrladr[actuator] != INPUTS * actuator:
        return "is not laid out as the env writes controls (every actuator a 3-input dcmotor, in order)"
    return None


def rated_speed(model: mujoco.MjModel, actuators: np.ndarray) -> np.ndarray:
    """No-load speed Vmax / K of each motor (rad/s): where the envelope reaches zero torque."""
    return model.actuator_gainprm[actuators, VMAX] / model.actuator_gainprm[actuators, K]


@dataclass(frozen=True)
class MotorEnvelope:
    """The torque-speed envelope of some motors, its constants read from the model once (the
    evaluation meter asks for it at every physics step)."""

    k_over_r: np.ndarray  # K / R: torque per volt
    k: np.ndarray  # back-EMF constant, V s/rad
    vmax: np.ndarray  # voltage limit, V
    limit: np.ndarray  # current limit as a torque, N m

    @classmethod
    def of(cls, model: mujoco.MjModel, actuators: np.ndarray) -> MotorEnvelope:
        g = model.actuator_gainprm[actuators]
        return cls(g[:, K] / g[:, R], g[:, K].copy(), g[:, VMAX].copy(), model.actuator_forcerange[actuators, 1].copy())

    def bounds(self, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lowest, highest) torque each motor can give at joint speed dq (N m)."""
        back_emf = self.k * dq
        neg_limit, neg_vmax = self._negated
        # np.minimum / np.maximum give np.clip's values at a fifth of its cost (the meter calls this
        # at every physics step); the current limit holds braking too
        high = np.minimum(np.maximum(self.k_over_r * (self.vmax - back_emf), neg_limit), self.limit)
        low = np.minimum(np.maximum(self.k_over_r * (neg_vmax - back_emf), neg_limit), self.limit)
        return low, high

    @cached_property
    def _negated(self) -> tuple[np.ndarray, np.ndarray]:
        negated = -self.limit, -self.vmax
        for array in negated:
            array.flags.writeable = False
        return negated


def flat_torque_to(model: mujoco.MjModel, actuators: np.ndarray, fraction: float) -> None:
    """Give the motors their full (current-limited) torque up to `fraction` of their no-load speed,
    then the line down to zero torque at it (in place; 0 leaves the MJCF's motors as they are).
    Where only the peak torque and the no-load speed are published the MJCF keeps the line from
    the peak torque at rest; a current-limited drive is flat until its back-EMF runs out of
    voltage, which this models as the winding resistance R = (1 - fraction) K Vmax / tau_max at the
    same K and voltage (the shipped motors' R is K Vmax / tau_max: their copper loss falls by the
    same factor). A shape flatter than the MJCF's own motor already is would raise R: refused."""
    if not fraction:
        return
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"the flat part of a torque-speed shape must be in [0, 1) of the no-load speed, "
                         f"got {fraction!r}")
    g = model.actuator_gainprm[actuators]
    resistance = (1.0 - fraction) * g[:, K] * g[:, VMAX] / model.actuator_forcerange[actuators, 1]
    higher = resistance > g[:, R] * (1.0 + 1e-9)
    if higher.any():
        own = 1.0 - g[higher, R] * model.actuator_forcerange[actuators[higher], 1] / (g[higher, K] * g[higher, VMAX])
        raise ValueError(f"motor_flat_to {fraction!r}: actuator {int(actuators[higher][0])}'s own motor is "
                         f"already flat to {float(own[0]):.2f} of its no-load speed; give a larger fraction")
    model.actuator_gainprm[actuators, R] = resistance


def heating_coefficient(model: mujoco.MjModel, actuators: np.ndarray) -> np.ndarray:
    """R / K^2 of each motor (W per (N m)^2): copper loss is this times tau^2."""
    g = model.actuator_gainprm[actuators]
    return g[:, R] / g[:, K] ** 2
