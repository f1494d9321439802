"""The terrain curriculum of `--task rough` (legged_gym's game-inspired curriculum, REFERENCES.md).

Env i always trains on one terrain type (types[i % len(types)]) and climbs that type's difficulty
ladder on its own: an episode in which the base got half way along the obstacle patch moves the env
one level up (even if it fell later), a fall short of that moves the env one level down. Levels
interpolate each type's size from `size_min` to `size_max`, so the hardest level is the most the
policy is asked to master, not the benchmark's ladder.

Envs on a `crossing_types` terrain get `crossing_command` instead of the training's sampled
commands: forward with heading hold, as the benchmark crosses a patch. The stairs run along x only,
so under commands sampled in every direction (and yaw rates up to 0.8 rad/s) an episode on stairs
hardly ever climbed them: the quadruped's stairs-up level stayed at 0.1-0.2 over 4,000 iterations
while rough reached 4.7 (measured).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from locobench.envs.tasks import CommandConfig
from locobench.envs.terrain import TERRAIN_KEYS, TerrainConfig

# forward at 0.3-0.8 m/s (the benchmark crosses terrain at 0.4), a little sideways, heading held
CROSSING_COMMAND = CommandConfig(sample=True, ranges=((0.3, 0.8), (-0.1, 0.1), (0.0, 0.0)), resample_s=5.0,
                                 ramp_s=0.5, heading_hold=True)


@dataclass(frozen=True)
class TerrainCurriculum:
    """Types, their size range and the level ladder; the layout of every curriculum terrain.

    A type listed twice gets twice the envs (each entry with its own size range)."""

    types: tuple[str, ...] = ("flat", "rough", "slope", "stairs_up", "stairs_down")
    size_min: tuple[float, ...] = (0.0, 0.01, 3.0, 0.02, 0.02)  # per type, in TERRAIN_KEYS units
    size_max: tuple[float, ...] = (0.0, 0.05, 15.0, 0.10, 0.08)
    levels: int = 10
    start_level: int = 0
    crossing_types: tuple[str, ...] = ()  # types whose episodes get crossing_command
    crossing_command: CommandConfig = CROSSING_COMMAND
    # a wide, long course, so that sampled headings and backward commands stay on it
    base: TerrainConfig = TerrainConfig(type="flat", patch_start=0.5, patch_length=4.0, width=6.0,
                                        course_before=4.0, course_after=6.0)

    def __post_init__(self) -> None:
        if not self.types:
            raise ValueError("a terrain curriculum needs at least one terrain type")
        for name in ("size_min", "size_max"):
            if len(getattr(self, name)) != len(self.types):
                raise ValueError(f"{name} has {len(getattr(self, name))} entries for {len(self.types)} types")
        for t, lo, hi in zip(self.types, self.size_min, self.size_max, strict=True):
            if t != "flat" and t not in TERRAIN_KEYS:
                raise ValueError(f"terrain type {t!r} cannot be in a curriculum; expected flat or one of: "
                                 f"{', '.join(TERRAIN_KEYS)}")
            if t != "flat" and not 0 < lo <= hi:
                raise ValueError(f"{t}: sizes must satisfy 0 < size_min <= size_max, got {lo!r}, {hi!r}")
        unknown = [t for t in self.crossing_types if t not in self.types]
        if unknown:
            raise ValueError(f"crossing_types {unknown!r} are not in the curriculum's types {self.types!r}")
        if self.levels < 1:
            raise ValueError(f"levels must be >= 1, got {self.levels}")
        if not 0 <= self.start_level < self.levels:
            raise ValueError(f"start_level must be in 0..{self.levels - 1}, got {self.start_level}")

    def terrain(self, type_index: int, level: int) -> TerrainConfig:
        """The terrain of one type at one level (sizes linear in the level)."""
        t = self.types[type_index]
        if t == "flat":
            return replace(self.base, type="flat")
        lo, hi = self.size_min[type_index], self.size_max[type_index]
        frac = level / (self.levels - 1) if self.levels > 1 else 1.0
        return replace(self.base, type=t, size=lo + frac * (hi - lo))

    def promotion_x(self) -> float:
        """x (m) the base must pass to move up: half way along the patch, as legged_gym promotes at
        half a tile. The whole 4 m patch took the quadruped ~12 s of steady 0.6 m/s command on
        2 cm stairs, which the sampled commands (resampled every 5 s) hardly ever give."""
        return self.base.patch_start + 0.5 * self.base.patch_length


class CurriculumState:
    """Per-env type and level of a TerrainCurriculum, updated as episodes end."""

    def __init__(self, curriculum: TerrainCurriculum, num_envs: int):
        self.curriculum = curriculum
        self.type_index = np.arange(num_envs) % len(curriculum.types)
        self.level = np.full(num_envs, curriculum.start_level, dtype=np.int64)

    def terrain(self, i: int) -> TerrainConfig:
        return self.curriculum.terrain(int(self.type_index[i]), int(self.level[i]))

    def command(self, i: int) -> CommandConfig | None:
        """Env i's command config: the crossing command on a crossing type, else None (the training's)."""
        c = self.curriculum
        return c.crossing_command if c.types[self.type_index[i]] in c.crossing_types else None

    def episode_ended(self, i: int, fell: bool, max_base_x: float) -> None:
        """Up a level if the base got past `promotion_x` (`max_base_x`: the episode's furthest x),
        down one after a fall short of it."""
        if max_base_x > self.curriculum.promotion_x():
            self.level[i] = min(self.level[i] + 1, self.curriculum.levels - 1)
        elif fell:
            self.level[i] = max(self.level[i] - 1, 0)

    def mean_level(self) -> dict[str, float]:
        """Mean level per terrain type (for the training log); a type listed twice is one entry."""
        names = np.array(self.curriculum.types)[self.type_index]
        return {t: float(np.mean(self.level[names == t])) for t in dict.fromkeys(self.curriculum.types)
                if t != "flat" and np.any(names == t)}
