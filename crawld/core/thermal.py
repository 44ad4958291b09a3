"""The simulated robot's heat and battery: what the sim worlds report as joint temperature,
motor current, temperature status and battery charge (docs/protocol.md "Health").

Per joint, the motor current comes from the simulated joint torque τ through the motor's torque
constant and the gear: I = τ / (G · Kt). A NAO joint's rated torque (its URDF effort) is the
motor's nominal torque through the gear, so G · Kt = effort / I_nominal and
I = (τ / effort) · I_nominal, I_nominal = nominal torque / Kt of the joint's motor type.

Motor types (Aldebaran's NAO "Motors" documentation as recalled, not verified against the
reference here: treat every figure as an ESTIMATE): type 1 (legs, 22NT82213P) no-load 8300 rpm,
stall 68 mN·m, nominal 16.1 mN·m; type 2 (head, shoulders, elbows, 17N88208E) 8400 rpm, 9.4,
4.9 mN·m; type 3 (wrists, hands, 16GT83210E) 10900 rpm, 14.3, 6.2 mN·m. Kt = V / ω_no-load at
the 21.6 V supply (an ideal motor), winding resistance R = V / I_stall. A cross-check that the
leg figures hang together: 8300 rpm through the type A / B leg gears (201.3, 130.85) gives
4.32 and 6.64 rad/s, against 4.162 and 6.402 rad/s max velocity in docs' NAO table.

Heat: the winding's Joule loss P = I² R, first-order cooling to the ambient:
C dT/dt = P − (T − T_a) / R_th, time constant τ_th = R_th · C; stepped exactly for a P held
over the step, so the model has the analytic steady state T_a + P · R_th at any step size.

Battery: charge drained by the motors' electrical power (Joule loss plus positive mechanical
power τ·ω; nothing regenerated) and a base load (CPU, boards), out of capacity_wh.
"""

from __future__ import annotations

import math
import re

import numpy as np

SUPPLY_V = 21.6  # NAO battery nominal voltage (estimate: the Li-ion pack's 6 × 3.6 V)

# type: (no-load rpm, stall torque N·m, nominal torque N·m) — estimates, see the docstring
MOTORS = {1: (8300.0, 0.068, 0.0161), 2: (8400.0, 0.0094, 0.0049), 3: (10900.0, 0.0143, 0.0062)}


def motor_type(name: str) -> int:
    """NAO's motor type of a joint by its name: legs 1, wrists and hands 3, the rest 2 (other
    robots' joints are classed by the same words: an estimate of an estimate)."""
    n = name.lower()
    if re.search(r"hip|knee|ankle", n):
        return 1
    if re.search(r"wrist|hand", n):
        return 3
    return 2


def motor_constants(kind: int) -> tuple[float, float]:
    """(I_nominal A, winding resistance Ω) of a motor type, from MOTORS at SUPPLY_V."""
    rpm, stall, nominal = MOTORS[kind]
    kt = SUPPLY_V / (rpm * 2 * math.pi / 60)  # N·m/A (= V·s/rad)
    return nominal / kt, SUPPLY_V / (stall / kt)


def steady_temperature(power_w, ambient_c: float, r_th: float):
    """The analytic steady state of C dT/dt = P − (T − T_a)/R_th."""
    return ambient_c + np.asarray(power_w) * r_th


class ThermalModel:
    """Per joint temperature from the joint torques, and the battery's charge.

    names, effort: the robot's joints (body order) and their rated torque; r_th K/W and tau_s s
    the thermal resistance and time constant (one value, or one per joint); ambient_c °C; the
    start temperature(s) t0_c; battery: capacity_wh, base_w, charge0 (0..1).
    """

    def __init__(self, names, effort, *, ambient_c: float, t0_c, r_th, tau_s,
                 capacity_wh: float, base_w: float, charge0: float,
                 status_c: tuple[float, float, float] = (75.0, 80.0, 90.0)):
        n = len(names)
        self.names = tuple(names)
        kinds = [motor_type(x) for x in names]
        consts = np.array([motor_constants(k) for k in kinds])
        self.i_nominal, self.r_winding = consts[:, 0], consts[:, 1]
        effort = np.asarray(effort, dtype=float)
        self._per_nm = np.where(effort > 0, self.i_nominal / np.where(effort > 0, effort, 1), 0.0)
        self.ambient_c = float(ambient_c)
        self.r_th = np.broadcast_to(np.asarray(r_th, dtype=float), (n,)).copy()
        self.tau_s = np.broadcast_to(np.asarray(tau_s, dtype=float), (n,)).copy()
        t0 = np.asarray(t0_c, dtype=float)
        if t0.ndim and t0.shape != (n,):
            raise ValueError(f"sim.joint_temp_c: {t0.size} values, expected one or {n} (one per "
                             "joint, body order)")
        self.temperature = np.broadcast_to(t0, (n,)).copy()
        self.current = np.zeros(n)
        self.peak = self.temperature.copy()
        self.capacity_j = capacity_wh * 3600.0
        self.base_w = base_w
        self.charge = float(charge0)
        self.power_w = base_w  # the battery's last load, W
        self.status_c = status_c

    def currents(self, tau) -> np.ndarray:
        """Motor current, A, for joint torques tau (N·m), signed as the torque."""
        return np.asarray(tau, dtype=float) * self._per_nm

    def step(self, dt: float, tau, dq) -> None:
        """Advance dt seconds with the torques tau and joint rates dq held over the step."""
        if dt <= 0:
            return
        i = self.current = self.currents(tau)
        heat = i * i * self.r_winding
        target = steady_temperature(heat, self.ambient_c, self.r_th)
        decay = np.exp(-dt / self.tau_s)
        self.temperature = target + (self.temperature - target) * decay
        np.maximum(self.peak, self.temperature, out=self.peak)
        mech = np.maximum(0.0, np.asarray(tau, dtype=float) * np.asarray(dq, dtype=float))
        self.power_w = self.base_w + float(heat.sum() + mech.sum())
        self.charge = max(0.0, self.charge - self.power_w * dt / self.capacity_j)

    def status(self) -> np.ndarray:
        """The robot's own temperature status per joint, as NAO reports it: 0 normal, 1 hot,
        2 very hot, 3 critical, at the status_c thresholds (estimates)."""
        return np.searchsorted(np.asarray(self.status_c), self.temperature, side="right").astype(
            np.uint8)

    def battery_current(self) -> float:
        """A, negative: discharging at the last load."""
        return -self.power_w / SUPPLY_V


def from_sim(sim, names, effort) -> ThermalModel:
    """The model of config section sim (crawld.config SimConfig) for joints names / effort:
    what the virtual robots (bridges/virtual_*.py) build, as the sim worlds do."""
    return ThermalModel(
        names, effort, ambient_c=sim.ambient_c,
        t0_c=sim.ambient_c if sim.joint_temp_c is None else sim.joint_temp_c,
        r_th=sim.thermal_r_kw, tau_s=sim.thermal_tau_s, capacity_wh=sim.battery_wh,
        base_w=sim.base_load_w, charge0=sim.battery_charge, status_c=tuple(sim.status_c))
