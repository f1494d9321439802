"""Procedural terrain for one episode: geometry, MuJoCo geoms and height queries.

Generation is a pure function of (config, seed), so an episode's ground can be rebuilt
exactly, and `Terrain.height` mirrors the geoms MuJoCo collides with, so spawn heights,
rewards and observations agree with what the robot actually touches.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from functools import cached_property

import mujoco
import numpy as np
from numpy.typing import ArrayLike

TERRAIN_TYPES = (
    "flat",
    "slope",
    "stairs_up",
    "stairs_down",
    "rough",
    "hidden_step",
    "gaps",
    "stepping_stones",
    "low_friction",
)
# Types whose geometry depends on the seed (the others are the same for every seed).
SEEDED_TERRAINS = ("rough", "stepping_stones")
# The physical quantity each type's size measures, and its difficulty ladder (level 0, 1, ...).
TERRAIN_KEYS: dict[str, str] = {
    "slope": "deg",
    "stairs_up": "rise",
    "stairs_down": "rise",
    "rough": "amp",
    "hidden_step": "height",
    "gaps": "width",
    "stepping_stones": "gap",
    "low_friction": "mu",
}
_STAIR_RISES = (0.03, 0.05, 0.08, 0.10, 0.12, 0.15)
TERRAIN_LADDERS: dict[str, tuple[float, ...]] = {
    "slope": (5, 10, 15, 20, 25, 30),
    "stairs_up": _STAIR_RISES,
    "stairs_down": _STAIR_RISES,
    "rough": (0.01, 0.02, 0.03, 0.04, 0.06, 0.08),
    "hidden_step": (0.03, 0.05, 0.08, 0.10, 0.12),
    "gaps": (0.05, 0.10, 0.15, 0.20, 0.25),
    # the gap between 0.40 m stones: with 10 cm gaps (and 0.15-0.40 m stones) no controller crossed
    # the first level; at 2 cm the learned and the LIP/ZMP quadrupeds do in 2 of 3 seeds, at 4 cm none did
    "stepping_stones": (0.01, 0.02, 0.03, 0.04, 0.05, 0.07, 0.10),
    "low_friction": (0.6, 0.4, 0.3, 0.2, 0.1),
}

_MIN_PATCH_LENGTH = 3.0  # m, the benchmark spec's shortest obstacle patch
_ZERO_ALLOWED = ("patch_start", "stone_jitter")  # every other number must be > 0
_RAMP_THICKNESS = 0.2  # m; ramps are boxes and only their top face matters
_HFIELD_BASE = 0.1  # m of solid heightfield below its lowest sample
_JITTER_GAP_FRACTION = 0.4  # stones move at most this fraction of their gap, so they never touch
# a terrain geom's contact priority: its friction and contact settings win over a robot geom's of a
# lower one (a robot's feet must stay below it, or the scenario's friction is not the ground's)
TERRAIN_PRIORITY = 1
# the terrain's contact (it wins, by priority): a 10 ms time constant, critically damped (5 physics
# steps; MuJoCo asks for at least two). MuJoCo's default 20 ms acted as a 1-2.5 cm suspension under
# impacts: a 5 cm drop of the Go1 sank 6.5 mm, its four feet's peak forces summing to 2.3x the weight;
# at 10 ms, 2.7 mm and 3.8x (the biped's soles 4.1x -> 7.9x), and walking feet sink 0.6 mm (quadruped) and
# 1.7-2.1 mm (biped) at the 95th percentile. 5 ms sank less still but made walking soles ring at 3-5x
# the weight, stiffer than a rubber-soled foot, and lost the biped's DCM walk on a 3 cm hidden step.
TERRAIN_SOLREF = (0.01, 1.0)
# the rest of the terrain's contact, set here so that it does not come from the robot's MJCF (a geom
# added to a robot's spec takes that file's default class): impedance 0.95-0.99 over 1 mm, no margin.
# MuJoCo takes a contact's margin and gap as the larger of its two geoms', priority or not: robot
# check refuses feet with either
TERRAIN_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
_TORSION_ROLLING = (0.005, 0.0001)
_OBSTACLE_RGBA = (0.62, 0.60, 0.56, 1.0)


@dataclass(frozen=True)
class TerrainConfig:
    """Which terrain to build; `size` (else `level` on the type's ladder) is its difficulty.

    'flat' has no ladder and ignores `size` and `level`.
    """

    type: str = "flat"
    size: float | None = None
    level: int = 0
    patch_start: float = 1.0
    patch_length: float = 3.0
    width: float = 4.0
    tread: float = 0.30
    plank_length: float = 0.5
    stone_size: float = 0.40
    stone_jitter: float = 0.02
    stones_width: float = 1.6
    rough_cell: float = 0.10
    pit_depth: float = 1.0
    course_before: float = 3.0
    course_after: float = 4.0
    friction: float = 0.9

    def __post_init__(self) -> None:
        if self.type not in TERRAIN_TYPES:
            raise ValueError(f"unknown terrain type {self.type!r}; expected one of: {', '.join(TERRAIN_TYPES)}")
        if isinstance(self.level, float) and self.level.is_integer():  # e.g. level=1.0 from a parsed string
            object.__setattr__(self, "level", int(self.level))
        if not isinstance(self.level, int) or isinstance(self.level, bool):
            raise ValueError(f"level must be a whole number, got {self.level!r}")
        for field in fields(self):
            value = getattr(self, field.name)
            if field.name in ("type", "level") or value is None:
                continue
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ValueError(f"{field.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{field.name} must be finite, got {value!r}")
            if value < 0 or (value == 0 and field.name not in _ZERO_ALLOWED):
                bound = ">= 0" if field.name in _ZERO_ALLOWED else "> 0"
                raise ValueError(f"{field.name} must be {bound}, got {value!r}")
        if self.patch_length < _MIN_PATCH_LENGTH:
            raise ValueError(f"patch_length must be >= {_MIN_PATCH_LENGTH} m, got {self.patch_length!r}")
        ladder = TERRAIN_LADDERS.get(self.type, ())
        if ladder and not 0 <= self.level < len(ladder):
            raise ValueError(
                f"level {self.level!r} out of range for {self.type!r}: its ladder has "
                f"{len(ladder)} levels (0..{len(ladder) - 1})"
            )
        if self.type == "slope" and self.value() >= 90:
            raise ValueError(f"slope must be < 90 deg, got {self.value()!r}")

    def value(self) -> float:
        """The resolved physical size: `size`, else the ladder value at `level` ('flat' -> 0)."""
        if self.type == "flat":
            return 0.0
        return float(self.size if self.size is not None else TERRAIN_LADDERS[self.type][self.level])


@dataclass(frozen=True, eq=False)
class HeightField:
    """Regular grid of world heights; `heights[i, j]` sits at (x0 + i*cell, y0 + j*cell)."""

    x0: float
    y0: float
    cell: float
    heights: np.ndarray

    def height(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """The surface MuJoCo collides with (same triangles); -inf outside the grid.

        MuJoCo splits each cell along the diagonal from its (low x, low y) corner to its
        (high x, high y) corner and interpolates linearly on each triangle.
        """
        u = (np.asarray(x, float) - self.x0) / self.cell
        v = (np.asarray(y, float) - self.y0) / self.cell
        nx, ny = self.heights.shape
        i = np.clip(np.floor(u), 0, nx - 2).astype(int)
        j = np.clip(np.floor(v), 0, ny - 2).astype(int)
        fu, fv = u - i, v - j
        h = self.heights
        h00, h10, h01, h11 = h[i, j], h[i + 1, j], h[i, j + 1], h[i + 1, j + 1]
        z = np.where(
            fu >= fv,
            h00 + (h10 - h00) * fu + (h11 - h10) * fv,
            h00 + (h11 - h01) * fu + (h01 - h00) * fv,
        )
        inside = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
        return np.where(inside, z, -np.inf)


def surface_height(boxes: np.ndarray, ramps: np.ndarray, hfield: HeightField | None, floor_z: float,
                   x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """Height of the highest of the boxes, ramps and heightfield covering (x, y), else the floor; broadcast."""
    if not len(boxes) and not len(ramps) and hfield is None:  # a bare floor
        return np.full(np.broadcast(np.asarray(x), np.asarray(y)).shape, floor_z)
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    px, py = x[..., None], y[..., None]
    b, r = boxes, ramps
    on_box = (b[:, 0] <= px) & (px <= b[:, 1]) & (b[:, 2] <= py) & (py <= b[:, 3])
    on_ramp = (r[:, 0] <= px) & (px <= r[:, 1]) & (r[:, 2] <= py) & (py <= r[:, 3])
    ramp_z = r[:, 4] + (r[:, 5] - r[:, 4]) * (px - r[:, 0]) / (r[:, 1] - r[:, 0])
    z = np.maximum(
        np.max(np.where(on_box, b[:, 5], -np.inf), axis=-1, initial=floor_z),
        np.max(np.where(on_ramp, ramp_z, -np.inf), axis=-1, initial=-np.inf),
    )
    return z if hfield is None else np.maximum(z, hfield.height(x, y))


@dataclass(frozen=True, eq=False)
class TerrainMap:
    """The terrain map a controller receives (RobotState.terrain_height is its `height`).

    It is built without the hidden pieces and holds nothing else (no config, no flags), so no
    field or method of what a controller is given can reach a hidden step.
    """

    boxes: np.ndarray  # (K, 6) of the known pieces only
    ramps: np.ndarray
    hfield: HeightField | None
    floor_z: float

    def height(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Known surface height at (x, y), broadcast."""
        return surface_height(self.boxes, self.ramps, self.hfield, self.floor_z, x, y)


@dataclass(frozen=True, eq=False)
class Terrain:
    """One episode's ground: solid boxes, ramps and an optional heightfield over a floor plane.

    Equality is identity (arrays make field-wise == ambiguous); arrays are read-only.
    """

    config: TerrainConfig
    boxes: np.ndarray  # (K, 6) xmin, xmax, ymin, ymax, zmin, zmax
    box_friction: np.ndarray  # (K,)
    box_hidden: np.ndarray  # (K,) bool, left out of height(include_hidden=False)
    ramps: np.ndarray  # (R, 6) x0, x1, ymin, ymax, z0, z1: top surface linear in x
    hfield: HeightField | None
    floor_z: float
    patch_start: float
    patch_end: float

    def __post_init__(self) -> None:
        arrays = [self.boxes, self.box_friction, self.box_hidden, self.ramps]
        for array in arrays + ([self.hfield.heights] if self.hfield else []):
            array.flags.writeable = False

    @property
    def goal_x(self) -> float:
        """x the base must pass to count as having crossed the patch."""
        return self.patch_end + 0.5

    def height(self, x: ArrayLike, y: ArrayLike, include_hidden: bool = False) -> np.ndarray:
        """Surface height at (x, y), broadcast: the highest piece covering it, else the floor.

        Hidden pieces (the hidden step) are what a blind robot cannot know about, so they
        are reported only with include_hidden=True (e.g. for spawning or ground truth).
        """
        boxes = self.boxes if include_hidden else self.boxes[~self.box_hidden]
        return surface_height(boxes, self.ramps, self.hfield, self.floor_z, x, y)

    @cached_property
    def known_map(self) -> TerrainMap:
        """What a controller may be told of this terrain: every piece but the hidden ones."""
        return TerrainMap(self.boxes[~self.box_hidden], self.ramps, self.hfield, self.floor_z)

    def add_to_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the floor plane and every terrain piece as static geoms of spec.worldbody."""
        texture = spec.add_texture(
            name="terrain_checker",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            rgb1=[0.35, 0.42, 0.48],
            rgb2=[0.28, 0.34, 0.39],
            width=256,
            height=256,
        )
        ground = spec.add_material(name="terrain_ground", texuniform=True, texrepeat=[1, 1])
        ground.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture.name
        body, mu = spec.worldbody, self.config.friction
        _add_geom(
            body,
            "terrain_floor",
            mu,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0, 0, 0.05],
            pos=[0, 0, self.floor_z],
            material=ground.name,
        )
        pieces = zip(self.boxes, self.box_friction, self.box_hidden, strict=True)
        for k, (box, box_mu, hidden) in enumerate(pieces):
            lo, hi = box[0::2], box[1::2]
            look = {"material": ground.name} if hidden else {"rgba": _OBSTACLE_RGBA}
            _add_geom(
                body,
                f"terrain_box{k}",
                box_mu,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=(lo + hi) / 2,
                size=(hi - lo) / 2,
                **look,
            )
        for k, (x0, x1, y0, y1, z0, z1) in enumerate(self.ramps):
            angle = math.atan2(z1 - z0, x1 - x0)
            normal = np.array([-math.sin(angle), 0.0, math.cos(angle)])  # local +z, world frame
            top_centre = np.array([x0 + x1, y0 + y1, z0 + z1]) / 2
            _add_geom(
                body,
                f"terrain_ramp{k}",
                mu,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=top_centre - normal * _RAMP_THICKNESS / 2,
                size=[math.hypot(x1 - x0, z1 - z0) / 2, (y1 - y0) / 2, _RAMP_THICKNESS / 2],
                quat=[math.cos(angle / 2), 0.0, -math.sin(angle / 2), 0.0],
                rgba=_OBSTACLE_RGBA,
            )
        if self.hfield is not None:
            _add_hfield(spec, self.hfield, mu)


def _add_geom(body: mujoco.MjsBody, name: str, mu: float, **attrs: object) -> None:
    """Static terrain geom: collides with robot geoms only, and its friction and contact settings win
    (a higher priority than any robot geom's); every contact setting is the terrain's own."""
    body.add_geom(
        name=name,
        contype=0,
        conaffinity=1,
        condim=3,
        priority=TERRAIN_PRIORITY,
        friction=[mu, *_TORSION_ROLLING],
        solref=list(TERRAIN_SOLREF),
        solimp=list(TERRAIN_SOLIMP),
        solmix=1.0,
        margin=0.0,
        gap=0.0,
        **attrs,
    )


def _add_hfield(spec: mujoco.MjSpec, field: HeightField, mu: float) -> None:
    """MuJoCo hfield rows run along y and columns along x, so its data is heights transposed."""
    nx, ny = field.heights.shape
    base = float(field.heights.min())
    span = float(field.heights.max()) - base or 1.0  # MuJoCo needs size[2] > 0
    half_x, half_y = (nx - 1) * field.cell / 2, (ny - 1) * field.cell / 2
    spec.add_hfield(
        name="terrain_hfield",
        size=[half_x, half_y, span, _HFIELD_BASE],
        nrow=ny,
        ncol=nx,
        userdata=((field.heights.T - base) / span).ravel(),
    )
    _add_geom(
        spec.worldbody,
        "terrain_hfield",
        mu,
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="terrain_hfield",
        pos=[field.x0 + half_x, field.y0 + half_y, base],
        rgba=_OBSTACLE_RGBA,
    )


def _boxes(*bounds: ArrayLike) -> np.ndarray:
    """(K, 6) boxes from xmin, xmax, ymin, ymax, zmin, zmax, broadcast against each other."""
    return np.atleast_2d(np.stack(np.broadcast_arrays(*bounds), axis=-1)).astype(float)


def _slabs(c: TerrainConfig, xmin: ArrayLike, xmax: ArrayLike, zmin: ArrayLike, zmax: ArrayLike) -> np.ndarray:
    """Boxes spanning the whole course width."""
    return _boxes(xmin, xmax, -c.width / 2, c.width / 2, zmin, zmax)


def _terrain(
    c: TerrainConfig,
    patch_end: float,
    boxes: ArrayLike = (),
    *,
    friction: ArrayLike | None = None,
    hidden: ArrayLike = False,
    ramps: ArrayLike = (),
    hfield: HeightField | None = None,
    floor_z: float = 0.0,
) -> Terrain:
    """Assemble a Terrain; per-box friction and hidden flags default to the ground's."""
    k = len(boxes)
    return Terrain(
        config=c,
        boxes=np.reshape(np.array(boxes, float), (-1, 6)),
        box_friction=np.broadcast_to(c.friction if friction is None else friction, k).astype(float),
        box_hidden=np.broadcast_to(hidden, k).astype(bool),
        ramps=np.reshape(np.array(ramps, float), (-1, 6)),
        hfield=hfield,
        floor_z=floor_z,
        patch_start=c.patch_start,
        patch_end=patch_end,
    )


def _flat(c: TerrainConfig, rng: np.random.Generator) -> Terrain:
    return _terrain(c, c.patch_start + c.patch_length)


def _slope(c: TerrainConfig, rng: np.random.Generator) -> Terrain:
    x0, x1, half = c.patch_start, c.patch_start + c.patch_length, c.width / 2
    top = c.patch_length * math.tan(math.radians(c.value()))
    plateau = _slabs(c, x1, x1 + c.course_after, 0.0, top)
    return _terrain(c, x1, plateau, ramps=[[x0, x1, -half, half, 0.0, top]])


def _stairs(c: TerrainConfig) -> tuple[np.ndarray, float]:
    """Step indices and where the last step's front edge (the patch end) lies."""
    n = max(1, round(c.patch_length / c.tread))
    return np.arange(n), c.patch_start + n * c.tread


def _stairs_up(c: TerrainConfig, rng: np.random.Generator) -> Terrain:
    """Stacked boxes from the ground up to the course end, so no cracks between steps."""
    k, end = _stairs(c)
    steps = _slabs(c, c.patch_start + k * c.tread, end + c.course_after, 0.0, (k + 1) * c.value())
    return _terrain(c, end, steps)


def _stairs_down(c: TerrainConfig, rng: np.random.Generator) -> Terrain:
    """Stacked boxes from the course start; the lowest step is the floor itself."""
    k, end = _stairs(c)
    rise = c.value()
    steps = _slabs(c, -c.course_before, c.patch_start + k * c.tread, 0.0, (len(k) - k) * rise)
    return _terrain(c, end, steps)


def _rough(c: TerrainConfig, rng: np.random.Generator) -> Terrain:
    """Random heightfield over the patch with a zero border, flush with the floor."""
    nx, ny = round(c.patch_length / c.rough_cell) + 1, round(c.width / c.rough_cell) + 1
    heights = rng.uniform(0.0, c.value(), (nx, ny))
    heights[[0, -1], :] = heights[:, [0, -1]] = 0.0
    # Round through float32, MuJoCo's storage, so height() matches the collision surface.
    span = float(heights.max()) or 1.0  # all-zero samples (tiny amp) need no scaling
    heights = (heights / span).astype(np.float32).astype(float) * span
    field = HeightField(c.patch_start, -(ny - 1) * c.rough_cell / 2, c.rough_cell, heights)
    return _terrain(c, c.patch_start + (nx - 1) * c.rough_cell, hfield=field)


def _hidden_step(c: TerrainConfig, rng: np.random.Generator) -> Terrain:
    x1 = c.patch_start + c.patch_length
    return _terrain(c, x1, _slabs(c, c.patch_start, x1, 0.0, c.value()), hidden=True)


def _gaps(c: TerrainConfig, rng: np.random.Generator) -> Terrain:
    """Gap, plank, gap, ... from the patch start until a gap reaches the patch end."""
    gap, pitch, x0 = c.value(), c.value() + c.plank_length, c.patch_start
    # Index of the first gap reaching the patch end (the epsilon keeps exact fits exact).
    last = max(0, math.ceil((c.patch_length - gap) / pitch - 1e-9))
    end = x0 + last * pitch + gap
    starts = np.concatenate([[-c.course_before], x0 + np.arange(last) * pitch + gap, [end]])
    stops = np.concatenate([[x0], x0 + np.arange(1, last + 1) * pitch, [end + c.course_after]])
    return _terrain(c, end, _slabs(c, starts, stops, -c.pit_depth, 0.0), floor_z=-c.pit_depth)


def _stepping_stones(c: TerrainConfig, rng: np.random.Generator) -> Terrain:
    """Jittered grid of square stones of stone_size over a pit, the ladder's gap apart and from the
    ground."""
    size, gap = c.stone_size, c.value()
    pitch = size + gap
    nx = max(1, round((c.patch_length - gap) / pitch))
    ny = max(1, math.floor((c.stones_width + gap) / pitch + 1e-9))
    end = c.patch_start + nx * pitch + gap
    cx, cy = np.meshgrid(
        c.patch_start + gap + size / 2 + np.arange(nx) * pitch,
        (np.arange(ny) - (ny - 1) / 2) * pitch,
        indexing="ij",
    )
    limit = min(c.stone_jitter, _JITTER_GAP_FRACTION * gap)
    cx, cy = np.stack([cx.ravel(), cy.ravel()]) + rng.uniform(-limit, limit, (2, nx * ny))
    half = size / 2
    stones = _boxes(cx - half, cx + half, cy - half, cy + half, -c.pit_depth, 0.0)
    ground = _slabs(c, [-c.course_before, end], [c.patch_start, end + c.course_after], -c.pit_depth, 0.0)
    return _terrain(c, end, np.concatenate([ground, stones]), floor_z=-c.pit_depth)


def _low_friction(c: TerrainConfig, rng: np.random.Generator) -> Terrain:
    """Contiguous boxes over a pit plane, so only the patch box can give the patch's friction."""
    x0, x1 = c.patch_start, c.patch_start + c.patch_length
    boxes = _slabs(c, [-c.course_before, x0, x1], [x0, x1, x1 + c.course_after], -c.pit_depth, 0.0)
    return _terrain(c, x1, boxes, friction=[c.friction, c.value(), c.friction], floor_z=-c.pit_depth)


_BUILDERS: dict[str, Callable[[TerrainConfig, np.random.Generator], Terrain]] = {
    "flat": _flat,
    "slope": _slope,
    "stairs_up": _stairs_up,
    "stairs_down": _stairs_down,
    "rough": _rough,
    "hidden_step": _hidden_step,
    "gaps": _gaps,
    "stepping_stones": _stepping_stones,
    "low_friction": _low_friction,
}


def generate_terrain(config: TerrainConfig, seed: int) -> Terrain:
    """Build the terrain of one episode; the same (config, seed) always gives the same terrain."""
    return _BUILDERS[config.type](config, np.random.default_rng(seed))
