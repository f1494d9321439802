"""A model-based controller in motor mode: read RobotState, return a JointCommand.

    python examples/custom_controller.py

This one holds a crouched pose with PD and the `stand` controller's gravity compensation, to show
the loop that every model-based controller in locobench runs (500 Hz here).
"""

import numpy as np

from locobench.controllers import ControllerStats, make_controller
from locobench.envs import Command, JointCommand, LocomotionEnv, RobotSpec, RobotState
from locobench.eval.runner import run_episode


class CrouchController:
    """Stand, 3 cm lower: PD to a bent pose plus the stand controller's gravity torques."""

    name = "crouch"
    control_dt = 0.002

    def __init__(self) -> None:
        self.stats = ControllerStats()

    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        self.spec = spec
        self.stand = make_controller("stand", spec, control_dt=self.control_dt)
        self.stand.reset(spec, state)
        self.q_target = spec.q_home.copy()
        for leg in spec.leg_joint_slices:  # bend hip pitch and knee of each leg a little
            self.q_target[leg.start + 1] += 0.15 if spec.n_legs == 4 else -0.1
            self.q_target[leg.start + 2 + (spec.n_legs == 2)] += -0.3 if spec.n_legs == 4 else 0.2
        self.stats.clear()

    def act(self, state: RobotState, command: Command) -> JointCommand:
        base = self.stand.act(state, command)
        self.stats.act_ms.append(self.stand.stats.act_ms[-1])
        return JointCommand(self.q_target, np.zeros_like(self.q_target), base.kp, base.kd, base.tau_ff)


if __name__ == "__main__":
    # the loop by hand ...
    ctrl = CrouchController()
    env = LocomotionEnv(robot="quadruped", action_mode="motor", control_dt=ctrl.control_dt)
    env.reset(seed=0)
    ctrl.reset(env.robot, env.robot_state())
    for _ in range(1000):
        env.step_command(ctrl.act(env.robot_state(), env.command))
    print(f"base height {env.data.qpos[2]:.3f} m (home {env.robot.nominal_height:.3f} m)")
    # ... or scored by the benchmark runner, like any registered controller
    record = run_episode("biped", CrouchController(), "push:dv=0.2,dir=90", seed=0)
    print({k: record[k] for k in ("success", "fell", "duration_s", "act_ms_p95")})
