"""What an evaluated episode measures at every physics step, beyond the controller's view.

The evaluation env (`measure_energy=True`) already steps the physics one step at a time to
integrate mechanical energy; this meter rides on the same loop and records how the robot meets
the ground and its motors:
- touch-down speed: the downward speed of a foot site in the step before its first contact;
- penetration: the deepest robot-terrain contact;
- stance slip: the horizontal speed of the foot's material point at its contact, for feet in
  contact after their first step of it (a rolling sphere's centre moves without slipping, so the
  site's own speed would count rolling as slip): its median, its 95th percentile, and slip events,
  each a stretch of contact in which one foot slides faster than SLIP_EVENT_SPEED for at least
  SLIP_EVENT_S (the brief slide of a landing foot is not one);
- envelope time: the fraction of steps in which any joint's torque sits on a bound of its motor's
  torque-speed envelope (current or voltage limit, envs/motors.py);
- copper heat: the integral of R/K^2 tau^2 over the joints (an electrical cost of transport).

Touch-downs and penetration are counted after the first SPAWN_SETTLE_S: a seed's joint noise
spawns the feet at different heights, and the drop of a few millimetres onto the ground (up to
7 mm of penetration in the first 0.05 s, measured) is the spawn's, not the controller's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from locobench.envs.motors import MotorEnvelope, heating_coefficient

ON_BOUND_NM = 1e-6  # a torque this close to an envelope bound is on it
_GEOM = mujoco.mjtObj.mjOBJ_GEOM  # looked up once: the meter passes it per foot in contact, every physics step
SPAWN_SETTLE_S = 0.25
SLIP_EVENT_SPEED = 0.2  # m/s of a foot in contact: a slide, not the creep of a loaded contact
SLIP_EVENT_S = 0.01


@dataclass
class MeterSummary:
    touchdown_count: int  # the touch-downs the speeds below are over
    touchdown_speed_median: float | None  # m/s, downward
    touchdown_speed_max: float | None
    penetration_max_mm: float
    slip_speed_median: float | None  # m/s, over every physics step of every foot in contact
    slip_speed_p95: float | None
    slip_events: int  # stretches of contact with a foot sliding faster than SLIP_EVENT_SPEED
    envelope_frac: float  # of physics steps
    copper_heat_j: float


@dataclass
class ContactMeter:
    """One episode's accumulators; `step` is called after every mj_step."""

    model: mujoco.MjModel
    foot_of_geom: list[int]  # per geom: foot index, or -1
    terrain_of_geom: list[bool]
    foot_sites: np.ndarray
    actuators: np.ndarray
    dofs: slice | np.ndarray
    dt: float
    touchdown: list[float] = field(default_factory=list)
    slip: list[float] = field(default_factory=list)
    penetration: float = 0.0
    on_envelope: int = 0
    steps: int = 0
    heat: float = 0.0
    slip_events: int = 0

    def __post_init__(self) -> None:
        n = len(self.foot_sites)
        self._prev_pos: np.ndarray | None = None
        self._prev_dq: np.ndarray | None = None  # joint speeds the last step's torques were computed at
        self._in_contact = [False] * n
        self._sliding = [0] * n  # physics steps each foot has been sliding
        self._event_steps = max(1, round(SLIP_EVENT_S / self.dt))
        self._heating = heating_coefficient(self.model, self.actuators)
        self._envelope = MotorEnvelope.of(self.model, self.actuators)
        self._vel6 = np.zeros(6)
        self._settle_steps = round(SPAWN_SETTLE_S / self.dt)
        self._elapsed = 0

    def step(self, d: mujoco.MjData) -> None:
        pos = d.site_xpos[self.foot_sites]
        vel = None if self._prev_pos is None else (pos - self._prev_pos) / self.dt
        contact = [False] * len(self.foot_sites)
        where: dict[int, tuple[int, int]] = {}  # foot -> (its geom, one contact of it)
        self._elapsed += 1
        settled = self._elapsed > self._settle_steps
        contacts = d.contact  # one view of the contact arrays (each attribute access builds one)
        if d.ncon:
            terrain, foot_of = self.terrain_of_geom, self.foot_of_geom
            dist = contacts.dist
            for k, (g1, g2) in enumerate(contacts.geom.tolist()):
                robot = g2 if terrain[g1] else g1
                if terrain[robot]:
                    continue
                if settled:
                    self.penetration = max(self.penetration, -float(dist[k]))
                foot = foot_of[robot]
                if foot >= 0:
                    contact[foot] = True
                    where.setdefault(foot, (robot, k))
        if vel is not None and settled:
            was = self._in_contact
            for i, now in enumerate(contact):
                sliding = 0
                if now and not was[i]:
                    self.touchdown.append(max(0.0, -float(vel[i, 2])))
                elif now:
                    geom, k = where[i]
                    speed = self._contact_point_speed(d, geom, contacts.pos[k])
                    self.slip.append(speed)
                    sliding = self._sliding[i] + 1 if speed > SLIP_EVENT_SPEED else 0
                    if sliding == self._event_steps:
                        self.slip_events += 1
                self._sliding[i] = sliding
        self._in_contact = contact
        self._prev_pos = pos
        tau = d.actuator_force[self.actuators]
        if self._prev_dq is not None:
            low, high = self._envelope.bounds(self._prev_dq)
            if ((tau <= low + ON_BOUND_NM) | (tau >= high - ON_BOUND_NM)).any():
                self.on_envelope += 1
            self.steps += 1
        self._prev_dq = d.qvel[self.dofs].copy()
        self.heat += float(self._heating @ (tau * tau)) * self.dt

    def _contact_point_speed(self, d: mujoco.MjData, geom: int, point: np.ndarray) -> float:
        """Horizontal speed of the geom's material point at `point` (world): v + w x r (its x and y)."""
        mujoco.mj_objectVelocity(self.model, d, _GEOM, geom, self._vel6, 0)
        w0, w1, w2, v0, v1, _ = self._vel6.tolist()
        c = d.geom_xpos[geom].tolist()
        r0, r1, r2 = point[0] - c[0], point[1] - c[1], point[2] - c[2]
        return float(np.hypot(v0 + (w1 * r2 - w2 * r1), v1 + (w2 * r0 - w0 * r2)))

    def summary(self) -> MeterSummary:
        td = np.asarray(self.touchdown)
        return MeterSummary(
            touchdown_count=int(td.size),
            touchdown_speed_median=float(np.median(td)) if td.size else None,
            touchdown_speed_max=float(td.max()) if td.size else None,
            penetration_max_mm=1e3 * self.penetration,
            slip_speed_median=float(np.median(self.slip)) if self.slip else None,
            slip_speed_p95=float(np.percentile(self.slip, 95)) if self.slip else None,
            slip_events=self.slip_events,
            envelope_frac=self.on_envelope / self.steps if self.steps else 0.0,
            copper_heat_j=self.heat,
        )
