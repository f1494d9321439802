"""A force planner of your own on the stepping stack, and nmpc's options beside it.

The stack does the gait, footholds, swing, touch-down and leg torques; a planner only answers a
PlanRequest with ground forces. This one shares the weight over the feet on the ground: enough to
stand for a while (nothing holds the attitude or the height, so it drifts and cannot walk).

    python examples/custom_planner.py
"""

import numpy as np
from locobench.controllers import make_controller
from locobench.controllers.srb import GRAVITY
from locobench.controllers.stepping import ForcePlan, PlannerContext, PlanRequest, SteppingConfig, SteppingStack
from locobench.envs import load_robot
from locobench.eval.runner import run_episode


class WeightSharing:
    name = "weight_sharing"
    period = step_dt = 0.02  # s between plans, and per step of the request's horizon
    horizon = 3

    def reset(self, context: PlannerContext) -> None:
        self.mass, self.per_foot = context.srb.params.mass, context.srb.per_foot

    def plan(self, request: PlanRequest) -> ForcePlan:
        down = request.contact[0] & request.landed  # scheduled stance feet that have touched down
        forces = np.zeros((len(down), self.per_foot))
        forces[down, 2] = self.mass * GRAVITY / max(int(down.sum()), 1)
        return ForcePlan(forces, ok=True, iterations=1)


spec = load_robot("quadruped")
stack = SteppingStack(spec, WeightSharing(), SteppingConfig(gait="stand"))
record = run_episode(spec, stack, "flat:vx=0,duration=2", seed=0)
print("weight_sharing stands:", record["success"], "plans:", len(stack.stats.act_ms) // stack.plan_ticks)

# nmpc with the seed's two-stage reference and its friction-centring regulariser, from a string too
nmpc = make_controller("nmpc:reference=lip,friction_centring=1e-4", "quadruped")
record = run_episode("quadruped", nmpc, "flat:vx=0.5,duration=3", seed=0)
print("nmpc:reference=lip walks:", record["success"], "vel_rmse", round(record["vel_rmse"], 3),
      "RTI step median ms", round(float(np.median(nmpc.stats.solve_ms)), 2))
