"""RobotBenchmark: what the benchmark asks of one robot (its gait cycle, the speeds its cases walk
at, the terrain it may meet), and the default a new robot gets: the Go1's, scaled to its size. A
robot's module (locobench.robots) gives its own."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from locobench.envs.robots import RobotSpec, own_or_scaled, size_scale

# the Go1's, what a robot with no benchmark settings starts from (scaled to its size)
REFERENCE_TERRAIN_HIGHS = {"deg": 45.0, "rise": 0.25, "amp": 0.15, "height": 0.25, "width": 0.8, "gap": 0.8, "mu": 2.0}
UNSCALED_KEYS = ("deg", "mu")  # a slope's angle and a friction do not grow with the robot


@dataclass(frozen=True)
class RobotBenchmark:
    """The benchmark's settings for one robot."""

    # s: the window of the push time's jitter and of the tracking averages (the controllers' gait cycle)
    gait_cycle_s: float
    push_vx: float  # m/s walked while pushed, where a push scenario gives no vx
    terrain_vx: float  # m/s of a crossing, where a terrain scenario gives no vx
    mismatch_vx: float  # m/s: its nominal walk (under a model mismatch where the family gives no vx; the timing bench)
    stair_tread: float  # m
    # per terrain size key, the largest a robot of the class could meet (beyond it a stair is a
    # climb, rough ground rubble, a gap a jump): scenarios beyond it are refused
    terrain_highs: Mapping[str, float]
    # terrain ladders that differ from the shared ones (envs/terrain.py TERRAIN_LADDERS)
    ladders: Mapping[str, tuple[float, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("gait_cycle_s", "push_vx", "terrain_vx", "mismatch_vx", "stair_tread"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"RobotBenchmark: {name} must be positive, got {value!r}")
        missing = sorted(set(REFERENCE_TERRAIN_HIGHS) - set(self.terrain_highs))
        if missing:
            raise ValueError(f"RobotBenchmark: terrain_highs lacks {missing}")


def scaled_benchmark(spec: RobotSpec) -> RobotBenchmark:
    """The Go1's settings for a robot without its own: lengths by its leg length over the Go1's,
    speeds by the square root of that (equal Froude numbers); the gait cycle is its controllers'
    (the default gait's period in its controller profile), which the push timing and the tracking
    windows must follow."""
    from locobench.controllers.gait import GAIT_TABLES
    from locobench.controllers.profiles import profile_for

    s = size_scale(spec)
    f = math.sqrt(s)
    profile = profile_for(spec)
    gait = profile.default_gait
    cycle = profile.gait_settings(gait).get("period", GAIT_TABLES[profile.gait_table][gait].period)
    return RobotBenchmark(
        gait_cycle_s=float(cycle), push_vx=0.3 * f, terrain_vx=0.4 * f, mismatch_vx=0.5 * f, stair_tread=0.30 * s,
        terrain_highs={k: v if k in UNSCALED_KEYS else v * s for k, v in REFERENCE_TERRAIN_HIGHS.items()})


def benchmark_of(spec: RobotSpec) -> RobotBenchmark:
    """The robot's own settings (its module's `benchmark()`), else the scaled default."""
    return own_or_scaled(spec, "benchmark", RobotBenchmark, scaled_benchmark)
