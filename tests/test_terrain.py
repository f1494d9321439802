"""Terrain geometry is checked by casting rays into the compiled MuJoCo model, not by
re-reading the generator's numbers, so the tests see what a robot would collide with."""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np
import pytest
from locobench.envs.terrain import (
    TERRAIN_LADDERS,
    TERRAIN_TYPES,
    Terrain,
    TerrainConfig,
    generate_terrain,
)

MM = 1e-3
RAY_TOP = 10.0  # m, rays start above every terrain
DOWN = np.array([0.0, 0.0, -1.0])


class Scene:
    """A model holding only the terrain, with vertical ray queries."""

    def __init__(self, terrain: Terrain) -> None:
        spec = mujoco.MjSpec.from_string("<mujoco/>")
        terrain.add_to_spec(spec)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)
        self.terrain = terrain

    def geom_at(self, x: float, y: float) -> tuple[float, int]:
        """Height of the first surface a downward ray at (x, y) hits, and that geom's id."""
        geom = np.zeros(1, np.int32)
        start = np.array([x, y, RAY_TOP])
        dist = mujoco.mj_ray(self.model, self.data, start, DOWN, None, 1, -1, geom)
        assert dist >= 0, f"ray at ({x}, {y}) hit nothing"
        return RAY_TOP - dist, int(geom[0])

    def z(self, x: float, y: float) -> float:
        return self.geom_at(x, y)[0]

    def zs(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x, y = np.broadcast_arrays(x, y)
        return np.array([self.z(a, b) for a, b in zip(x.flat, y.flat, strict=True)]).reshape(x.shape)

    def edge(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Bisect the segment a->b for where the ray height stops being the height at a."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        z_a = self.z(*a)
        for _ in range(40):
            mid = (a + b) / 2
            if abs(self.z(*mid) - z_a) < 1e-9:
                a = mid
            else:
                b = mid
        return (a + b) / 2

    def x_edges(self, y: float, step: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
        """Every height change along the course at this y: edge xs and the levels around them."""
        c = self.terrain.config
        xs = np.arange(-c.course_before + step, self.terrain.patch_end + c.course_after - step, step)
        z = self.zs(xs, np.full_like(xs, y))
        changes = np.flatnonzero(np.abs(np.diff(z)) > 1e-6)
        edges = np.array([self.edge([xs[i], y], [xs[i + 1], y])[0] for i in changes])
        levels = np.concatenate([z[:1], z[changes + 1]])
        return edges, levels


def scene(type_: str, seed: int = 0, **kwargs: float) -> Scene:
    return Scene(generate_terrain(TerrainConfig(type=type_, **kwargs), seed))


@pytest.mark.parametrize(
    ("type_", "rise", "tread"),
    [
        ("stairs_up", 0.15, 0.30),
        ("stairs_up", 0.03, 0.35),
        ("stairs_down", 0.15, 0.30),
        ("stairs_down", 0.08, 0.35),
    ],
)
def test_stairs_rise_and_tread(type_: str, rise: float, tread: float) -> None:
    s = scene(type_, size=rise, tread=tread)
    c = s.terrain.config
    edges, levels = s.x_edges(y=0.3)
    n = round(c.patch_length / tread)
    sign = 1 if type_ == "stairs_up" else -1
    assert len(edges) == n
    np.testing.assert_allclose(edges[0], c.patch_start, atol=MM)
    np.testing.assert_allclose(np.diff(edges), tread, atol=MM)
    np.testing.assert_allclose(np.diff(levels), sign * rise, atol=MM)
    np.testing.assert_allclose(levels[-1 if sign > 0 else 0], n * rise, atol=MM)
    np.testing.assert_allclose(levels[0 if sign > 0 else -1], 0.0, atol=MM)


def test_stairs_down_spawn_is_on_the_platform() -> None:
    s = scene("stairs_down", level=3)
    np.testing.assert_allclose(s.terrain.height(0.0, 0.0, include_hidden=True), s.z(0.0, 0.0), atol=MM)
    assert s.z(0.0, 0.0) > 0.5


@pytest.mark.parametrize("deg", [5.0, 17.0, 30.0])
def test_slope_angle_and_plateau(deg: float) -> None:
    s = scene("slope", size=deg)
    c = s.terrain.config
    x0, x1 = c.patch_start, c.patch_start + c.patch_length
    top = c.patch_length * math.tan(math.radians(deg))
    a, b = x0 + 0.5, x1 - 0.5
    measured = math.degrees(math.atan2(s.z(b, 0.3) - s.z(a, 0.3), b - a))
    assert abs(measured - deg) < 0.1
    np.testing.assert_allclose(s.z(x1 + 1.0, -0.4), top, atol=MM)
    # No lip or step where the ramp meets the ground and the plateau.
    np.testing.assert_allclose(
        s.zs(np.array([x0 - MM, x0 + MM]), np.zeros(2)),
        [0.0, MM * math.tan(math.radians(deg))],
        atol=1e-6,
    )
    np.testing.assert_allclose(s.zs(np.array([x1 - MM, x1 + MM]), np.zeros(2)), top, atol=MM)


@pytest.mark.parametrize("width", [0.05, 0.25])
def test_gaps_widths_and_pit(width: float) -> None:
    s = scene("gaps", size=width)
    c = s.terrain.config
    edges, levels = s.x_edges(y=0.1)
    np.testing.assert_allclose(levels[::2], 0.0, atol=1e-9)
    np.testing.assert_allclose(levels[1::2], -c.pit_depth, atol=1e-9)
    starts, stops = edges[0::2], edges[1::2]
    assert len(starts) >= 2 and len(starts) == len(stops)
    np.testing.assert_allclose(stops - starts, width, atol=MM)
    np.testing.assert_allclose(starts[1:] - stops[:-1], c.plank_length, atol=MM)
    np.testing.assert_allclose(starts[0], c.patch_start, atol=MM)
    assert stops[-1] >= c.patch_start + c.patch_length - MM
    np.testing.assert_allclose(s.zs((starts + stops) / 2, np.full_like(starts, -1.5)), -c.pit_depth, atol=1e-9)


def test_hidden_step_height_is_real_but_not_reported() -> None:
    s = scene("hidden_step", level=4)
    c, t = s.terrain.config, s.terrain
    x = np.linspace(c.patch_start + 0.1, c.patch_start + c.patch_length - 0.1, 7)
    y = np.linspace(-1.5, 1.5, 7)
    np.testing.assert_allclose(s.zs(x, y), 0.12, atol=MM)
    np.testing.assert_allclose(s.z(c.patch_start - 0.1, 0.0), 0.0, atol=MM)
    np.testing.assert_allclose(t.height(x, y), 0.0)
    np.testing.assert_allclose(t.height(x, y, include_hidden=True), 0.12)


@pytest.mark.parametrize("size,gap", [(0.40, 0.01), (0.40, 0.10), (0.15, 0.10)])
def test_stepping_stones_sizes_and_no_overlap(size: float, gap: float) -> None:
    s = scene("stepping_stones", seed=7, size=gap, stone_size=size)
    c, t = s.terrain.config, s.terrain
    pit = -c.pit_depth / 2
    outside = c.stones_width / 2 + 0.2  # only ground and pit out here
    ground_end = s.edge([c.patch_start - 0.5, outside], [c.patch_start + 0.5, outside])[0]
    ground_start = s.edge([t.patch_end + 0.5, outside], [t.patch_end - 0.5, outside])[0]
    # Box centres only seed the search; each stone's extent is measured by rays.
    boxes = t.boxes[(t.boxes[:, 0] > ground_end) & (t.boxes[:, 1] < ground_start)]
    assert len(boxes) >= 4
    rects = []
    for cx, cy in zip(boxes[:, :2].mean(1), boxes[:, 2:4].mean(1), strict=True):
        assert s.z(cx, cy) == pytest.approx(0.0, abs=1e-9)
        far = size + gap / 2
        xmin, xmax = (s.edge([cx, cy], [cx + d * far, cy])[0] for d in (-1, 1))
        ymin, ymax = (s.edge([cx, cy], [cx, cy + d * far])[1] for d in (-1, 1))
        beyond = [s.z(xmin - MM, cy), s.z(xmax + MM, cy), s.z(cx, ymin - MM), s.z(cx, ymax + MM)]
        assert max(beyond) < pit
        rects.append((xmin, xmax, ymin, ymax))
    rects = np.array(rects)
    np.testing.assert_allclose(rects[:, 1] - rects[:, 0], size, atol=MM)
    np.testing.assert_allclose(rects[:, 3] - rects[:, 2], size, atol=MM)
    assert rects[:, 0].min() > ground_end and rects[:, 1].max() < ground_start
    assert np.abs(rects[:, 2:]).max() <= c.stones_width / 2 + c.stone_jitter + MM
    a, b = rects[:, None], rects[None]
    overlap = (a[..., 0] < b[..., 1]) & (b[..., 0] < a[..., 1]) & (a[..., 2] < b[..., 3]) & (b[..., 2] < a[..., 3])
    assert not overlap[~np.eye(len(rects), dtype=bool)].any()


@pytest.mark.parametrize("amp", [0.01, 0.08, 1e-6])
def test_rough_heights_border_and_exact_hfield(amp: float) -> None:
    s = scene("rough", seed=3, size=amp)
    field = s.terrain.hfield
    nx, ny = field.heights.shape
    x_end, y_end = field.x0 + (nx - 1) * field.cell, field.y0 + (ny - 1) * field.cell
    gx, gy = np.meshgrid(np.linspace(field.x0, x_end, 47), np.linspace(field.y0, y_end, 33))
    z = s.zs(gx, gy)
    assert z.min() >= -1e-6 and z.max() <= amp + 1e-6
    assert z.max() - z.min() >= 0.8 * amp
    border_y = np.linspace(field.y0, y_end, 25)
    border_x = np.linspace(field.x0, x_end, 25)
    for bx, by in [
        (field.x0, border_y),
        (x_end, border_y),
        (border_x, field.y0),
        (border_x, y_end),
    ]:
        np.testing.assert_allclose(s.zs(bx, by), 0.0, atol=1e-6)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(field.x0, x_end, 300), rng.uniform(field.y0, y_end, 300)
    np.testing.assert_allclose(field.height(x, y), s.zs(x, y), atol=1e-6)
    assert np.isneginf(field.height(field.x0 - 0.1, 0.0))


def test_low_friction_patch_uses_its_mu() -> None:
    s = scene("low_friction", size=0.2, friction=0.8)
    c = s.terrain.config
    mid = c.patch_start + c.patch_length / 2
    for x, mu in [
        (mid, 0.2),
        (c.patch_start - 0.5, 0.8),
        (c.patch_start + c.patch_length + 0.5, 0.8),
    ]:
        z, geom = s.geom_at(x, 0.0)
        assert z == pytest.approx(0.0, abs=1e-9)
        np.testing.assert_allclose(s.model.geom_friction[geom], [mu, 0.005, 0.0001])


@pytest.mark.parametrize("type_", TERRAIN_TYPES)
def test_height_matches_rays_everywhere(type_: str) -> None:
    s = scene(type_, seed=5, level=1)
    t, c = s.terrain, s.terrain.config
    rng = np.random.default_rng(2)
    x = rng.uniform(-c.course_before, t.patch_end + c.course_after, 400)
    y = rng.uniform(-c.width / 2 - 0.3, c.width / 2 + 0.3, 400)
    pieces = np.concatenate([t.boxes, t.ramps])
    near_x = np.abs(x[:, None] - pieces[:, :2].ravel()).min(1, initial=np.inf) < 2 * MM
    near_y = np.abs(y[:, None] - pieces[:, 2:4].ravel()).min(1, initial=np.inf) < 2 * MM
    keep = ~(near_x | near_y)
    assert keep.sum() > 300
    np.testing.assert_allclose(t.height(x[keep], y[keep], include_hidden=True), s.zs(x[keep], y[keep]), atol=MM)


@pytest.mark.parametrize("type_", TERRAIN_TYPES)
def test_geoms_are_static_terrain_with_priority(type_: str) -> None:
    m = scene(type_, level=1).model
    for i in range(m.ngeom):
        assert m.geom(i).name.startswith("terrain_")
        assert m.geom_bodyid[i] == 0
        contact = (m.geom_contype[i], m.geom_conaffinity[i], m.geom_condim[i], m.geom_priority[i])
        assert contact == (0, 1, 3, 1)


def test_add_to_spec_beside_an_existing_floor() -> None:
    spec = mujoco.MjSpec.from_string("""
        <mujoco>
          <asset>
            <texture name="floor" type="2d" builtin="checker" width="8" height="8"/>
            <material name="floor" texture="floor"/>
          </asset>
          <worldbody><geom name="floor" type="plane" size="1 1 0.1" material="floor"/></worldbody>
        </mujoco>""")
    generate_terrain(TerrainConfig(type="rough"), 0).add_to_spec(spec)
    assert spec.compile().ngeom == 3


def test_height_broadcasts() -> None:
    t = generate_terrain(TerrainConfig(type="stairs_up"), 0)
    assert t.height(np.zeros((3, 1)), np.zeros(4)).shape == (3, 4)
    assert t.height(0.0, 0.0).shape == ()
    assert t.goal_x == t.patch_end + 0.5


@pytest.mark.parametrize(
    ("type_", "random_part"),
    [("rough", lambda t: t.hfield.heights), ("stepping_stones", lambda t: t.boxes)],
)
def test_seed_determines_terrain(type_: str, random_part: Callable[[Terrain], np.ndarray]) -> None:
    a, b, other = (generate_terrain(TerrainConfig(type=type_), seed) for seed in (4, 4, 5))
    np.testing.assert_array_equal(random_part(a), random_part(b))
    assert not np.array_equal(random_part(a), random_part(other))


def test_terrain_arrays_are_read_only() -> None:
    t = generate_terrain(TerrainConfig(type="gaps"), 0)
    with pytest.raises(ValueError):
        t.boxes[0, 0] = 1.0


def test_level_resolves_to_ladder_value() -> None:
    for type_, ladder in TERRAIN_LADDERS.items():
        for level, value in enumerate(ladder):
            assert TerrainConfig(type=type_, level=level).value() == value
    assert TerrainConfig(type="gaps", size=0.12, level=4).value() == 0.12
    assert TerrainConfig().value() == 0.0


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"type": "lava"}, ["'lava'", "flat, slope, stairs_up"]),
        ({"type": "slope", "level": 6}, ["level 6", "6 levels"]),
        ({"type": "gaps", "level": -1}, ["level -1", "5 levels"]),
        ({"type": "gaps", "size": -0.1}, ["size", "-0.1"]),
        ({"type": "rough", "size": 0.0}, ["size", "0.0"]),
        ({"type": "flat", "width": float("nan")}, ["width", "nan"]),
        ({"type": "flat", "patch_length": 2.0}, ["patch_length", "2.0"]),
        ({"type": "slope", "size": 90.0}, ["slope", "90"]),
    ],
)
def test_invalid_configs_name_the_bad_value(kwargs: dict, words: list[str]) -> None:
    with pytest.raises(ValueError) as error:
        TerrainConfig(**kwargs)
    for word in words:
        assert word in str(error.value)
