"""A model-based controller in motor mode: read RobotState, return a JointCommand.

    python examples/custom_controller.py

This one holds a crouched pose (about 3 cm lower) with PD and the `stand` controller's gravity
compensation, to show the loop that every model-based controller in locobench runs (500 Hz here).

A controller in your own package plugs into the benchmark by its import path, `module:Factory`,
with options after another colon; the factory is called as `Factory(spec, **options)`:

    PYTHONPATH=examples locobench eval --robot quadruped biped \\
        --controller custom_controller:CrouchController:depth=0.5 --scenario push:dv=0.2,dir=90 \\
        --workers 2 --out runs/crouch

A controller named by import path runs in a process of its own, which imports the module itself and
receives only the RobotState and the command (nothing of the simulator), so it must be importable
there (installed, or on PYTHONPATH as here). `run_sweep` takes the same string in an `EpisodeSpec`.
"""

from pathlib import Path
from tempfile import mkdtemp

import numpy as np
from locobench.controllers import ControllerStats, make_controller
from locobench.envs import Command, JointCommand, LocomotionEnv, RobotSpec, RobotState
from locobench.eval.episode import EpisodeSpec
from locobench.eval.runner import run_episode
from locobench.eval.sweep import run_sweep

# per-leg joint offsets that lower the hip and keep the foot under it (and flat): hip pitch +d, knee -2d
# for the quadruped's (abd, hip, knee) legs; hip pitch -d, knee +2d, ankle pitch -d for the biped's
# (yaw, roll, pitch, knee, ankle pitch, ankle roll) legs
CROUCH = {4: np.array([0.0, 0.1, -0.2]), 2: np.array([0.0, 0.0, -0.1, 0.2, -0.1, 0.0])}


class CrouchController:
    """Stand, a few cm lower: PD to a bent pose plus the stand controller's gravity torques.
    `depth` scales the bend (1: about 3 cm lower)."""

    name = "crouch"
    control_dt = 0.002

    def __init__(self, spec: RobotSpec, depth: float = 1.0) -> None:
        if not 0.0 <= depth <= 2.0:
            raise ValueError(f"crouch: depth must be in [0, 2], got {depth!r}")
        self.depth = float(depth)
        self.stats = ControllerStats()

    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        self.spec = spec
        self.stand = make_controller("stand", spec, control_dt=self.control_dt)
        self.stand.reset(spec, state)
        self.q_target = spec.q_home + self.depth * np.tile(CROUCH[spec.n_legs], spec.n_legs)
        self.stats.clear()

    def act(self, state: RobotState, command: Command) -> JointCommand:
        base = self.stand.act(state, command)
        self.stats.act_ms.append(self.stand.stats.act_ms[-1])
        return JointCommand(self.q_target, np.zeros_like(self.q_target), base.kp, base.kd, base.tau_ff)


if __name__ == "__main__":
    # the loop by hand ...
    env = LocomotionEnv(robot="quadruped", action_mode="motor", control_dt=CrouchController.control_dt)
    env.reset(seed=0)
    ctrl = CrouchController(env.robot)
    ctrl.reset(env.robot, env.robot_state())
    for _ in range(1000):
        env.advance(ctrl.act(env.robot_state(), env.command))
    print(f"base height {env.data.qpos[2]:.3f} m (home {env.robot.nominal_height:.3f} m)")
    # ... or scored by the benchmark runner, like any registered controller: an instance ...
    record = run_episode("quadruped", CrouchController(env.robot), "push:dv=0.2,dir=90", seed=0)
    print({k: record[k] for k in ("success", "fell", "duration_s", "act_ms_p95")})
    # ... or its import path, which each episode's own process builds (what --workers needs); running
    # this file puts its folder on sys.path, and those processes inherit that
    jobs = [EpisodeSpec(robot, "custom_controller:CrouchController:depth=0.5", "flat:vx=0,duration=1", seed=0)
            for robot in ("quadruped", "biped")]
    records = run_sweep(jobs, Path(mkdtemp(prefix="locobench-")), workers=2, progress=False)
    print([(r["robot"], r["controller"], r["success"]) for r in records])
