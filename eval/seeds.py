"""`locobench bench --what seeds`: the comparisons of the seed papers, re-measured on our robots.

Rathod's NMPC (LTVOpt vs SQPOpt): the quadruped trots at 0.5 m/s under `nmpc` planning over 100
nodes of 40 ms (the seed's 4 s horizon, at its 25 Hz); at the end of that walk its last request is
solved two ways, each from the same reference:
- LTVOpt: one QP, the nonlinear dynamics linearised along the reference;
- SQPOpt: Gauss-Newton SQP (the same step repeated) to convergence.
Each is timed from a cold OSQP workspace (median of `repeats`; setup and factorisation included,
as a one-off solve has them), once at nmpc's own QP tolerance (1e-4) and once at 1e-8, where a
defect is the linearisation's alone. A solution's dynamic infeasibility is the largest defect of
the nonlinear RK4 dynamics along it (max over nodes and states, SI units: rad, m, rad/s, m/s).
The seed used Gurobi and reported 200 ms against 1-1.2 s, and that LTVOpt "may be dynamically
infeasible".
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np
from locobench.controllers.base import ControllerStats
from locobench.controllers.nmpc import NMPCPlanner
from locobench.controllers.stepping import PlannerContext

RTI_ROW = "NMPC RTI (its own QP, one step)"


def _walk_and_keep_last_request(ctrl: Any, robot: str, scenario: str) -> tuple[dict[str, Any], Any]:
    """(record, the last PlanRequest) of a seed-0 episode of a stepping controller."""
    from locobench.eval.runner import run_episode

    requests = []
    plan = ctrl.planner.plan

    def recording(request):
        requests.append(request)
        return plan(request)

    ctrl.planner.plan = recording
    record = run_episode(robot, ctrl, scenario, seed=0)
    return record, requests[-1]


def ltv_vs_sqp(robot: str = "quadruped", nodes: int = 100, node_dt: float = 0.04, speed: float = 0.5,
               walk_s: float = 2.0, repeats: int = 3, tolerances: tuple[float, ...] = (1e-4, 1e-8)
               ) -> list[dict[str, Any]]:
    """LTVOpt and SQPOpt on one request of a trot planned over `nodes` x `node_dt` (module
    docstring), one row per OSQP tolerance: nmpc's own (1e-4), and a tight one, where a defect is
    the linearisation's alone."""
    from locobench.controllers import make_controller

    ctrl = make_controller("nmpc", robot, horizon=nodes, mpc_dt=node_dt)
    record, request = _walk_and_keep_last_request(ctrl, robot, f"flat:vx={speed},duration={walk_s}")
    rows = []
    for eps in tolerances:
        config = replace(ctrl.planner.config, eps_abs=eps, eps_rel=eps, max_iter=50_000)

        def fresh(config=config) -> NMPCPlanner:  # a new OSQP workspace: each timed solve starts cold
            planner = NMPCPlanner(config, ctrl.spec)
            planner.reset(PlannerContext(ctrl.spec, ctrl.srb, ControllerStats(), ctrl.profile))
            return planner

        ltv_ms, sqp_ms, steps = [], [], []
        for _ in range(repeats):
            planner = fresh()
            start = planner.reference_point(request)
            t0 = time.perf_counter()
            ltv = planner.rti_step(request, start)
            ltv_ms.append((time.perf_counter() - t0) * 1e3)
            planner = fresh()
            t0 = time.perf_counter()
            sqp, n_steps, converged = planner.iterate(request, max_steps=50, around=start)
            sqp_ms.append((time.perf_counter() - t0) * 1e3)
            steps.append(n_steps)
        if not (ltv.qp.ok and sqp.qp.ok):
            raise RuntimeError(f"seed bench: a QP failed (LTVOpt ok={ltv.qp.ok}, SQPOpt ok={sqp.qp.ok}, eps {eps})")
        rows.append({
            "robot": robot, "nodes": nodes, "node_dt": node_dt, "speed": speed, "eps": eps,
            "walked": bool(record["success"]), "walk_vel_rmse": record["vel_rmse"],
            "ltv_ms": float(np.median(ltv_ms)), "sqp_ms": float(np.median(sqp_ms)),
            "sqp_steps": int(np.median(steps)), "sqp_converged": converged,
            "ltv_defect": planner.defect(request, ltv), "sqp_defect": planner.defect(request, sqp),
            "ltv_sqp_force_gap": float(np.abs(ltv.inputs - sqp.inputs).max()),
        })
    return rows


def seeds_markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| robot | horizon | OSQP eps | LTVOpt ms (target <= 20) | SQPOpt ms | SQP steps (converged) | LTVOpt defect | "
        "SQPOpt defect | largest force difference, N | the 2 s walk planning with it |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        walk = f"walked, vel RMSE {r['walk_vel_rmse']:.3f}" if r["walked"] else "fell"
        lines.append(
            f"| {r['robot']} | {r['nodes']} x {r['node_dt'] * 1e3:.0f} ms, trot {r['speed']} m/s | {r['eps']:g} | "
            f"{r['ltv_ms']:.1f} | "
            f"{r['sqp_ms']:.1f} | {r['sqp_steps']} ({'yes' if r['sqp_converged'] else 'no'}) | "
            f"{r['ltv_defect']:.2e} | {r['sqp_defect']:.2e} | "
            f"{r['ltv_sqp_force_gap']:.1f} | {walk} |")
    return "\n".join(lines)


def ilqg_vs_sqp(robot: str = "quadruped", speed: float = 1.0, horizon: int = 10, walk_s: float = 2.0,
                repeats: int = 3, max_iterations: int = 100, footholds: bool = False) -> dict[str, Any]:
    """The bounding seed's comparison on our robot: one request of a bound at `speed` (planned over
    one gait cycle, `horizon` nodes of 30 ms), solved three ways on the same problem - iLQG to
    convergence from the heuristic, IPOPT on the same transcription from the same guess, NMPC's
    one RTI step - each timed (median of `repeats`) and scored by ilqg's own cost. NMPC's step
    solves its own problem (the same model, constraints and state weights, but its forces pulled
    toward the shared weight, no ratio term), so its cost gap is what one QP of another objective
    leaves, not a solver's accuracy. With `footholds`, iLQG and IPOPT also choose every landing's
    foothold (the seed's u = [r, f]); NMPC keeps the stack's, and each row's `foothold_gap` is its
    largest foothold distance from IPOPT's."""
    from locobench.controllers import make_controller
    from locobench.controllers.ilqg import ILQGPlanner
    from locobench.controllers.ilqg_solver import open_loop
    from locobench.controllers.nmpc import NMPCConfig, NMPCPlanner

    ctrl = make_controller(f"ilqg:gait=bound,horizon={horizon},footholds={str(footholds).lower()}", robot)
    record, request = _walk_and_keep_last_request(ctrl, robot, f"flat:vx={speed},duration={walk_s}")

    def fresh(planner_class, config):
        planner = planner_class(config, ctrl.spec)
        planner.reset(PlannerContext(ctrl.spec, ctrl.srb, ControllerStats(), ctrl.profile))
        return planner

    base = ctrl.planner.config
    judge = fresh(ILQGPlanner, base)
    problem = judge.trajectory(request)
    x0 = problem.start(request.x0)

    def scored(vs: np.ndarray) -> tuple[float, np.ndarray]:
        """ilqg's cost of the controls (rolled out through the model) and their forces (N, m)."""
        xs, vs = open_loop(problem, x0, vs)
        return problem.cost(xs, vs), problem.inputs(vs)[0]

    def landings(vs: np.ndarray) -> np.ndarray:
        """(landings, 2): each landing's foothold offset (none without footholds)."""
        return problem.deltas(vs)[problem.land] if footholds else np.zeros((0, 2))

    rows: dict[str, dict[str, Any]] = {}
    times, result = [], None
    for _ in range(repeats):
        planner = fresh(ILQGPlanner, replace(base, max_iterations=max_iterations, tolerance=1e-10))
        t0 = time.perf_counter()
        planner.plan(request)
        times.append((time.perf_counter() - t0) * 1e3)
        result = planner.last
    cost, forces = scored(result.us)
    rows["iLQG"] = {"ms": float(np.median(times)), "iterations": result.iterations, "converged": result.converged,
                    "cost": cost, "forces": forces, "costs": list(result.costs), "footholds": landings(result.us)}
    times, sol = [], None
    ipopt = fresh(ILQGPlanner, replace(base, solver="ipopt"))
    for _ in range(repeats + 1):  # the first builds the NLP (not timed)
        ipopt._solution = None  # each from the heuristic, as iLQG
        t0 = time.perf_counter()
        ipopt.plan(request)
        times.append((time.perf_counter() - t0) * 1e3)
        sol = ipopt.last
    cost, forces = scored(sol.vs)
    rows["SQP (IPOPT)"] = {"ms": float(np.median(times[1:])), "iterations": sol.iterations, "converged": sol.ok,
                           "cost": cost, "forces": forces, "footholds": landings(sol.vs)}
    times = []
    nmpc_config = NMPCConfig(horizon=horizon, mpc_dt=base.mpc_dt, q_weights=tuple(judge.weights))
    for _ in range(repeats):
        rti = fresh(NMPCPlanner, nmpc_config)
        t0 = time.perf_counter()
        step = rti.rti_step(request, rti.reference_point(request))
        times.append((time.perf_counter() - t0) * 1e3)
    v_rti = judge.controls(judge.box.of_forces(step.inputs, request.foot_yaw))  # the stack's footholds
    cost, forces = scored(v_rti)
    rows[RTI_ROW] = {"ms": float(np.median(times)), "iterations": 1, "converged": bool(step.qp.ok), "cost": cost,
                     "forces": forces, "footholds": landings(v_rti)}
    reference = rows["SQP (IPOPT)"]
    for row in rows.values():
        row["cost_gap"] = (row["cost"] - reference["cost"]) / abs(reference["cost"])
        row["force_gap"] = float(np.abs(row["forces"] - reference["forces"]).max())
        gaps = np.linalg.norm(row["footholds"] - reference["footholds"], axis=1)
        row["foothold_gap"] = float(gaps.max()) if len(gaps) else float("nan")
        row["foothold_move"] = (float(np.linalg.norm(row["footholds"], axis=1).max()) if len(row["footholds"])
                                else float("nan"))
    return {"robot": robot, "speed": speed, "horizon": horizon, "node_dt": base.mpc_dt, "walked": record["success"],
            "walk_vel_rmse": record["vel_rmse"], "weight": judge.box.weight, "rows": rows, "footholds": footholds,
            "landings": int(problem.land.sum()) if footholds else 0}


def ilqg_seed_markdown(out: dict[str, Any]) -> str:
    feet = out.get("footholds", False)
    what = (f"footholds and forces chosen ({out['landings']} landings in the horizon)" if feet
            else "forces chosen, the stack's footholds")
    lines = [
        f"One request of a bound at {out['speed']} m/s ({out['robot']}, {out['horizon']} nodes of "
        f"{out['node_dt'] * 1e3:.0f} ms, one gait cycle; {what}), each solver from the seed's heuristic:",
        "",
        "| solver | ms | iterations | converged | cost (ilqg's) | cost above IPOPT's (relative) | largest force "
        "difference from IPOPT's over the horizon, N |" + (" largest foothold distance from IPOPT's, m | largest "
                                                            "foothold move from the stack's, m |" if feet else ""),
        "|---|---|---|---|---|---|---|" + ("---|---|" if feet else ""),
    ]
    for name, r in out["rows"].items():
        row = (f"| {name} | {r['ms']:.1f} | {r['iterations']} | {'yes' if r['converged'] else 'no'} | "
               f"{r['cost']:.6g} | {r['cost_gap']:+.1e} | {r['force_gap']:.2g} |")
        if feet:
            row += f" {r['foothold_gap']:.2g} | {r['foothold_move']:.3f} |"
        lines.append(row)
    costs = out["rows"]["iLQG"]["costs"]
    shown = ", ".join(f"{c:.5g}" for c in costs[:8]) + (" ..." if len(costs) > 8 else "")
    lines += ["", f"iLQG's cost after each accepted iteration (the convergence plot's points): {shown}",
              f"(robot weight {out['weight']:.0f} N)"]
    return "\n".join(lines)
