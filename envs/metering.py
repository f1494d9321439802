"""What an evaluated episode measures at every physics step, beyond the controller's view.

The evaluation env (`measure_energy=True`) already steps the physics one step at a time to
integrate mechanical energy; this meter rides on the same loop and records how the robot meets
the ground and its motors:
- touch-downs: a foot's first contact after at least FLIGHT_S out of contact (a real flight; a
  re-contact within it is the same landing); per touch-down the downward speed of the foot site in
  the step before it and the impulse of the foot's normal force over the first IMPACT_S;
- normal force: each foot's peak normal force over the episode, over the robot's weight;
- penetration: per physics step and foot in contact, its deepest terrain contact (the 95th
  percentile and the maximum), and the deepest contact between two legs;
- stance slip: the horizontal speed of the foot's material point at its contact, for feet in
  contact after their first step of it (a rolling sphere's centre moves without slipping, so the
  site's own speed would count rolling as slip): its median, its 95th percentile, and slip events,
  each a stretch of contact in which one foot slides faster than SLIP_EVENT_SPEED for at least
  SLIP_EVENT_S (the brief slide of a landing foot is not one);
- envelope time: the fraction of steps in which any joint's torque sits on a bound of its motor's
  torque-speed envelope (current or voltage limit, envs/motors.py);
- electrical energy: the integral over the joints of max(0, tau dq + R/K^2 tau^2), the motor's
  mechanical power plus its copper loss, with no regeneration (a braking joint's power goes into
  its own copper loss, and what is left over is not returned to the battery); R and K are each
  dcmotor's, from its MJCF `nominal` (the rated voltage, stall torque and no-load speed:
  envs/motors.py), R as the episode's motors have it (a `motor_flat_to` shape lowers it); the
  copper loss alone is kept too.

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
FLIGHT_S = 0.05  # s out of contact before a contact counts as a touch-down
IMPACT_S = 0.02  # s after a touch-down over which its normal-force impulse is summed


@dataclass
class MeterSummary:
    touchdown_count: int  # the touch-downs the speeds below are over (after a flight of FLIGHT_S)
    touchdown_speed_median: float | None  # m/s, downward
    touchdown_speed_max: float | None
    touchdown_impulse_median: float | None  # N s of normal force over the first IMPACT_S of a touch-down
    peak_force_bw: list[float]  # per foot, its largest normal force over the robot's weight
    penetration_p95_mm: float | None  # over the physics steps of every foot in contact
    penetration_max_mm: float
    leg_penetration_max_mm: float  # the deepest contact between two of the robot's legs
    slip_speed_median: float | None  # m/s, over every physics step of every foot in contact
    slip_speed_p95: float | None
    slip_events: int  # stretches of contact with a foot sliding faster than SLIP_EVENT_SPEED
    envelope_frac: float  # of physics steps
    copper_heat_j: float
    electrical_energy_j: float  # mechanical power plus copper loss, per joint, none regenerated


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
    weight: float = 1.0  # N, the robot's weight (normal forces are reported over it)
    settle_s: float = SPAWN_SETTLE_S  # s before anything is counted (a drop test counts from the start)
    touchdown: list[float] = field(default_factory=list)
    slip: list[float] = field(default_factory=list)
    penetration: float = 0.0
    leg_penetration: float = 0.0  # m, the deepest contact between two legs
    on_envelope: int = 0
    steps: int = 0
    heat: float = 0.0
    electrical: float = 0.0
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
        self._settle_steps = round(self.settle_s / self.dt)
        self._elapsed = 0
        self._flight_steps = max(1, round(FLIGHT_S / self.dt))
        self._impact_steps = max(1, round(IMPACT_S / self.dt))
        self._airborne = [self._flight_steps] * n  # physics steps each foot has been out of contact
        self._impact: list[tuple[int, float] | None] = [None] * n  # per foot: (steps left, impulse so far)
        self.impulses: list[float] = []
        self.peak_force = [0.0] * n
        self.depths: list[float] = []
        self._force6 = np.zeros(6)

    def _start_impact(self, foot: int, normal: float) -> None:
        """A landing's impulse window opens with this step's normal force (a one-step window is
        complete at once)."""
        impulse = normal * self.dt
        if self._impact_steps == 1:
            self.impulses.append(impulse)
        else:
            self._impact[foot] = (self._impact_steps - 1, impulse)

    def step(self, d: mujoco.MjData) -> None:
        pos = d.site_xpos[self.foot_sites]
        vel = None if self._prev_pos is None else (pos - self._prev_pos) / self.dt
        contact = [False] * len(self.foot_sites)
        where: dict[int, tuple[int, int]] = {}  # foot -> (its geom, one contact of it)
        normal = [0.0] * len(self.foot_sites)  # N, each foot's summed normal force
        depth = [0.0] * len(self.foot_sites)  # m, each foot's deepest contact
        self._elapsed += 1
        settled = self._elapsed > self._settle_steps
        contacts = d.contact  # one view of the contact arrays (each attribute access builds one)
        if d.ncon:
            terrain, foot_of = self.terrain_of_geom, self.foot_of_geom
            dist = contacts.dist
            for k, (g1, g2) in enumerate(contacts.geom.tolist()):
                if not (terrain[g1] or terrain[g2]):  # two of the robot's legs touching
                    if settled:
                        self.leg_penetration = max(self.leg_penetration, -float(dist[k]))
                    continue
                robot = g2 if terrain[g1] else g1
                if terrain[robot]:
                    continue
                if settled:
                    self.penetration = max(self.penetration, -float(dist[k]))
                foot = foot_of[robot]
                if foot >= 0:
                    contact[foot] = True
                    where.setdefault(foot, (robot, k))
                    depth[foot] = max(depth[foot], -float(dist[k]))
                    mujoco.mj_contactForce(self.model, d, k, self._force6)
                    normal[foot] += float(self._force6[0])
        if settled:
            for i, now in enumerate(contact):
                if now:
                    self.depths.append(depth[i])
                    self.peak_force[i] = max(self.peak_force[i], normal[i])
                impact = self._impact[i]
                if impact is not None:
                    left, impulse = impact
                    impulse += normal[i] * self.dt
                    self._impact[i] = (left - 1, impulse) if left > 1 else None
                    if left == 1:
                        self.impulses.append(impulse)
        if vel is not None and settled:
            was = self._in_contact
            for i, now in enumerate(contact):
                sliding = 0
                if now and not was[i]:
                    if self._airborne[i] >= self._flight_steps:  # a landing, not a re-contact
                        self.touchdown.append(max(0.0, -float(vel[i, 2])))
                        self._start_impact(i, normal[i])
                elif now:
                    geom, k = where[i]
                    speed = self._contact_point_speed(d, geom, contacts.pos[k])
                    self.slip.append(speed)
                    sliding = self._sliding[i] + 1 if speed > SLIP_EVENT_SPEED else 0
                    if sliding == self._event_steps:
                        self.slip_events += 1
                self._sliding[i] = sliding
        for i, now in enumerate(contact):
            self._airborne[i] = 0 if now else self._airborne[i] + 1
        self._in_contact = contact
        self._prev_pos = pos
        tau = d.actuator_force[self.actuators]
        if self._prev_dq is not None:
            low, high = self._envelope.bounds(self._prev_dq)
            if ((tau <= low + ON_BOUND_NM) | (tau >= high - ON_BOUND_NM)).any():
                self.on_envelope += 1
            self.steps += 1
        dq = d.qvel[self.dofs]
        self._prev_dq = dq.copy()
        copper = self._heating * (tau * tau)
        self.heat += float(copper.sum()) * self.dt
        self.electrical += float(np.maximum(tau * dq + copper, 0.0).sum()) * self.dt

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
            touchdown_impulse_median=float(np.median(self.impulses)) if self.impulses else None,
            peak_force_bw=[f / self.weight for f in self.peak_force],
            penetration_p95_mm=1e3 * float(np.percentile(self.depths, 95)) if self.depths else None,
            penetration_max_mm=1e3 * self.penetration,
            leg_penetration_max_mm=1e3 * self.leg_penetration,
            slip_speed_median=float(np.median(self.slip)) if self.slip else None,
            slip_speed_p95=float(np.percentile(self.slip, 95)) if self.slip else None,
            slip_events=self.slip_events,
            envelope_frac=self.on_envelope / self.steps if self.steps else 0.0,
            copper_heat_j=self.heat,
            electrical_energy_j=self.electrical,
        )
