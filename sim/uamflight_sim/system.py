"""One lockstep physics step of the whole simulated system, synchronous and fast.

Order per step k (time t = k dt after the step): controllers and sensors due at this step run on the
state before the step, the rotor lag advances, the wrench is applied (PyBullet clears it after every
step, so it is re-applied each step), the servo bus cycle runs, then PyBullet steps. Samples produced
at a step are appended to the `out_*` lists, which the caller drains (the backend turns them into
port samples). Everything is integer-step scheduled, so the run is deterministic.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb

from uamflight.config.vehicle import ARM_SIDES, VehicleConfig
from uamflight_sim.physics import frames as pf
from uamflight_sim.physics.servos import ARM_OFFSET, DEFAULT_SPEC, SERVO_SPECS, Servos
from uamflight_sim.physics.world import World
from uamflight_sim.plant.faults import NO_EFFECTS, FaultEffects, injector_for, world_scenario
from uamflight_sim.plant.hardware import AttitudeErrors, DelayLine, JointHardware, PositionDelay
from uamflight_sim.plant.motors import RotorModel
from uamflight_sim.plant.sensors import Disturbance, Estimate, Gyro, VectorStream
from uamflight_sim.px4.autopilot import Autopilot, AutopilotParams
from uamflight_sim.scenario import Scenario

Vec3 = tuple[float, float, float]

_ORIGIN = (0.0, 0.0, 0.0)
_LINK_FRAME = pb.LINK_FRAME
#: The disturbance torque is refreshed at this divisor of the physics rate (its spectrum is slow).
DISTURBANCE_DIV = 4


class SimulatedSystem:
    def __init__(
        self,
        vehicle: VehicleConfig,
        scenario: Scenario,
        seed: int | None = None,
        gui: bool = False,
        autopilot: AutopilotParams | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.scenario = scenario
        self.rng_seed = scenario.seed if seed is None else seed
        self.rng = np.random.default_rng(self.rng_seed)
        self.world = World(vehicle, world_scenario(scenario), gui=gui)  # roof faults move the roof only
        hz = scenario.physics_hz
        self.dt_s = 1.0 / hz
        mm = scenario.mismatch
        self.ap = Autopilot(vehicle, hz, autopilot)
        # The rotor lag advances with each motor-command update (the rate loop), exactly discretized;
        # its wrench is re-applied every physics step.
        self.rotors = RotorModel(
            vehicle,
            self.ap.div_rate * self.dt_s,
            self.world.params.com_body_m,
            mm.thrust_scale,
            mm.motor_time_constant_s,
        )
        self._wrench = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.gyro = Gyro(scenario.noise, scenario.gyro_rate_hz, self.rng)
        self.ap_gyro = Gyro(scenario.noise, self.ap.params.rate_hz, self.rng, bias=False)
        self.est = Estimate(scenario.noise, self.rng)
        self.dist = Disturbance(scenario.noise, self.dt_s * DISTURBANCE_DIV, self.rng)
        w = self.world
        self.div_gyro = max(1, round(hz / scenario.gyro_rate_hz))
        self.div_motor = max(1, round(hz / scenario.motor_rate_hz))
        self.div_arms = max(1, round(hz / scenario.arms_rate_hz))
        # The real vehicle's error sources (sim/hardware.py); all None for the ideal simulator.
        hw = scenario.hardware
        on = hw.any
        ratios = [s.gear_ratio for side in ARM_SIDES for s in vehicle.arms[side].servos]
        stall = [
            SERVO_SPECS.get(s.model, DEFAULT_SPEC).stall_torque_nm * s.gear_ratio
            for side in ARM_SIDES
            for s in vehicle.arms[side].servos
        ]
        r_el, l_el = (vehicle.arms[side].link_lengths_m[2] for side in ARM_SIDES)
        elbows = (r_el, l_el)
        self.joint_hw = (
            JointHardware(hw, ratios, stall, elbows, self.rng_seed, self.div_arms * self.dt_s) if on else None
        )
        self.servos = Servos(
            vehicle,
            w.body,
            w.arm_joints,
            w.cid,
            self.dt_s,
            VectorStream(self.rng, 12),
            scenario.noise.joint_position_counts,
            math.hypot(scenario.noise.current_a, hw.servo_current_noise_a),
            self.joint_hw,
            hw.servo_current_lsb_a,
        )
        self._arm_delay = DelayLine[tuple[list[float], list[float], list[float]]](hw.joint_state_latency_s)
        self._arm_delay_on = hw.joint_state_latency_s > 0.0
        self._mocap_delay = PositionDelay(hw.mocap_latency_s) if hw.mocap_latency_s > 0.0 else None
        self._att_err = AttitudeErrors(hw) if on else None
        self.k = 0
        self.t_s = 0.0
        self.est_t_s = 0.0  # when the autopilot's estimate was last updated
        self.external_torque_body_nm = (0.0, 0.0, 0.0)  # test hook: an extra torque on the body
        self.out_gyro: list[tuple[float, float, float, float]] = []
        self.out_motors: list[tuple[float, tuple[float, ...]]] = []
        self.out_arms: list[tuple[float, list[float], list[float], list[float]]] = []
        self.first_contact_s: dict[str, float] = {}
        self._roof_links = self._ee_links()
        self._sched = self._schedule()
        self._period = len(self._sched)
        self._force = (0.0, 0.0, 0.0)
        self._torque = (0.0, 0.0, 0.0)
        self._body, self._cid = w.body, w.cid
        self._apply_force = pb.applyExternalForce
        self._apply_torque = pb.applyExternalTorque
        self._step_sim = pb.stepSimulation
        self._get_pose = pb.getBasePositionAndOrientation
        self._get_velocity = pb.getBaseVelocity
        self._tau_d = (0.0, 0.0, 0.0)
        # Initial estimate so that arm() records the resting pose as home.
        self.read_state(full=True)
        self.ap.pos, self.ap.vel, self.ap.q = self.true_pos, self.true_vel, self.true_q
        # Injected faults (plant/faults.py); None unless the scenario has one, so the default step runs none.
        servo_ids = tuple(s.id for side in ARM_SIDES for s in vehicle.arms[side].servos)
        self.faults = injector_for(scenario, servo_ids, self.rng_seed)
        self._fault_effects = NO_EFFECTS

    def _ee_links(self) -> dict[int, str]:
        li = self.world.link_index
        out: dict[int, str] = {li[f"{s}_l3"]: s for s in ARM_SIDES}
        out.update({li[f"{s}_l2"]: s for s in ARM_SIDES})
        return out

    def read_state(self, full: bool) -> None:
        """Read the base state from PyBullet: attitude and body rates, and with `full` position/velocity."""
        # Direct PyBullet calls, no wrappers: this runs at the rate-loop rate (500 Hz).
        pos, q = self._get_pose(self._body, physicsClientId=self._cid)
        lin, ang = self._get_velocity(self._body, physicsClientId=self._cid)
        self.q_pb = q
        x, y, z, w = q
        # pf.quat_pb_to_ned, inlined: (-x, w, -z, y), canonical with w >= 0.
        self.true_q = (x, -w, z, -y) if x > 0.0 else (-x, w, -z, y)
        self.true_rates = pf.body_rates(q, ang)
        if full:
            self.true_pos = self.world.body_origin_ned(pos, q)
            # Velocity of the body origin: v_com - w x (R c).
            rx, ry, rz = pf.rotate_pb(q, self.world.params.com_body_m)
            wx, wy, wz = ang
            v = (lin[0] - (wy * rz - wz * ry), lin[1] - (wz * rx - wx * rz), lin[2] - (wx * ry - wy * rx))
            self.true_vel = pf.pb_to_ned(v)

    def _schedule(self) -> list[tuple[bool, bool, bool, bool, bool, bool, bool]]:
        """Per step phase: (rate, gyro, pos, att, motor, disturbance, arms) flags, precomputed (no modulo)."""
        ap = self.ap
        divs = (
            ap.div_rate,
            self.div_gyro,
            ap.div_pos,
            ap.div_att,
            self.div_motor,
            DISTURBANCE_DIV,
            self.div_arms,
        )
        period = math.lcm(*divs)
        return [tuple(k % d == 0 for d in divs) for k in range(period)]  # type: ignore[misc]

    def step(self) -> None:
        k = self.k
        ap = self.ap
        t = self.t_s
        do_rate, do_gyro, do_pos, do_att, do_motor, do_dist, do_arms = self._sched[k % self._period]
        if do_rate or do_gyro:
            self.read_state(full=do_pos)
            if do_pos:
                self.est_t_s = t
                md = self._mocap_delay
                ap.pos = self.est.position(self.true_pos if md is None else md.push(t, self.true_pos))
                if self._att_err is not None:
                    self._att_err.mocap_sample(self.true_q)
                ap.vel = self.est.velocity(self.true_vel)
                ap.position_step(t)
            if do_att:
                ae = self._att_err
                ap.q = self.est.attitude(self.true_q if ae is None else ae.apply(self.true_q))
                ap.attitude_step()
            wx, wy, wz = self.true_rates
            if do_rate:
                self._wrench = self.rotors.step(ap.rate_step(self.ap_gyro.sample(wx, wy, wz)))
            if do_gyro:
                gx, gy, gz = self.gyro.sample(wx, wy, wz)
                if self.faults is None:
                    self.out_gyro.append((t, gx, gy, gz))
                elif not self.faults.gyro_silent(t):
                    gx, gy, gz = self.faults.gyro(t, gx, gy, gz)
                    self.out_gyro.append((t, gx, gy, gz))
            self._update_wrench()
        if do_motor:
            self.out_motors.append((t, tuple(ap.u)))
        if do_dist:
            self._tau_d = self.dist.step() if ap.armed else (0.0, 0.0, 0.0)
            self._update_wrench()
        # PyBullet clears external forces after every step: re-apply (LINK_FRAME, at the base CoM).
        self._apply_force(self._body, -1, self._force, _ORIGIN, _LINK_FRAME, physicsClientId=self._cid)
        self._apply_torque(self._body, -1, self._torque, _LINK_FRAME, physicsClientId=self._cid)
        if do_arms:
            self.servos.apply()
            if self.joint_hw is not None:
                self._arms_touching(self.joint_hw)
            q, qd, cur = self.servos.read()
            if self.faults is not None:
                cur = self.faults.currents(t, cur, self.div_arms * self.dt_s)
            if self._arm_delay_on:
                q, qd, cur = self._arm_delay.push(t, (q, qd, cur))
            self.out_arms.append((t, q, qd, cur))
            self._check_first_contacts(t)
        if self.faults is not None:
            self._apply_faults(self.faults.step(t, self.first_contact_s))
        self._step_sim(physicsClientId=self._cid)
        self.k = k = k + 1
        self.t_s = k * self.dt_s

    def step_until_sample(self, k_limit: int) -> None:
        """Step until a step produced a sample (an `out_*` list is not empty) or k reaches k_limit."""
        step, og, om, oa = self.step, self.out_gyro, self.out_motors, self.out_arms
        while self.k < k_limit:
            step()
            if og or om or oa:
                return

    def _apply_faults(self, eff: FaultEffects) -> None:
        """This step's gusts; the held torque and limp joints when they changed (from the next step on)."""
        for f in eff.gust_forces_ned_n:
            self.apply_force_ned(f)
        prev = self._fault_effects
        if eff is prev:
            return
        self._fault_effects = eff
        if eff.torque_body_nm != prev.torque_body_nm:
            self.set_external_torque(eff.torque_body_nm)
        for j in eff.limp_joints:
            if j not in prev.limp_joints:
                self.servos.set_joint_enabled(j, False)  # torque off: only the gear train's backdrive

    def apply_force_ned(self, force_ned_n: Vec3) -> None:
        """A world-frame force at the body's CoM for the coming physics step only (NED) [N]."""
        pos, _ = self._get_pose(self._body, physicsClientId=self._cid)
        pb.applyExternalForce(
            self._body, -1, pf.ned_to_pb(force_ned_n), pos, pb.WORLD_FRAME, physicsClientId=self._cid
        )

    def set_external_torque(self, torque_body_nm: Vec3) -> None:
        """An extra body torque (FRD) [N m], held until changed (faults and tests)."""
        self.external_torque_body_nm = torque_body_nm
        self._update_wrench()

    def _update_wrench(self) -> None:
        fx, fy, fz, mx, my, mz = self._wrench
        dx, dy, dz = self._tau_d
        ex, ey, ez = self.external_torque_body_nm
        self._force = (fx, fy, fz)
        self._torque = (mx + dx + ex, my + dy + ey, mz + dz + ez)

    def _arms_touching(self, hw: JointHardware) -> None:
        """Which arms touch the roof or the ground now (stowed, the end-effectors rest on the ground):
        their joints take the compliant chain's contact load."""
        touching = {self._roof_links.get(link) for link in self.world.touching_anything()}
        for side, first in ARM_OFFSET.items():
            on = side in touching
            for j in range(first, first + 3):
                hw.touching[j] = on

    def _check_first_contacts(self, t: float) -> None:
        """First time each arm touched the roof (at the bus rate: 10 ms resolution by default)."""
        if len(self.first_contact_s) == 2:
            return
        for link in self.world.touching_roof():
            side = self._roof_links.get(link)
            if side is not None and side not in self.first_contact_s:
                self.first_contact_s[side] = t

    def place_at_rest(
        self, origin_ned: Vec3, q_ned: tuple[float, float, float, float], joints: dict[str, Vec3]
    ) -> None:
        """Teleport the disarmed vehicle (servos holding `joints`), estimate and home included."""
        ap = self.ap
        ap.disarm()
        ap.landed = True
        self.world.place(origin_ned, q_ned, joints)
        for side, first in ARM_OFFSET.items():
            if side in joints:
                self.servos.command(first, joints[side], self.servos.v_max[first])
        self.servos.apply()
        self.rotors.reset()
        self._wrench = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._update_wrench()
        self.read_state(full=True)
        ap.pos, ap.vel, ap.q = self.true_pos, self.true_vel, self.true_q
        if self._mocap_delay is not None:
            self._mocap_delay.reset()  # a teleport: no interpolation across it

    def run_for(self, duration_s: float) -> None:
        """Step synchronously (tests and the benchmark); drops the sample lists as it goes."""
        n = math.ceil(duration_s / self.dt_s - 1e-9)
        for _ in range(n):
            self.step()
            if len(self.out_gyro) > 10000:
                self.drain()

    def drain(self) -> None:
        self.out_gyro.clear()
        self.out_motors.clear()
        self.out_arms.clear()

    def close(self) -> None:
        self.world.close()
