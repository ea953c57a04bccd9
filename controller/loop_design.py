"""Discrete-time design of the three kinds of regulator (paper, step 6) at the control period, with
the loop's delay in it: the wheel speed loops, the bend loop and the extension loops.

The delay: in Gauss-Seidel order the command of step k acts on the sensors of step k; in Jacobi
order (libcosim, any sampled loop) on those of step k - 1; a sensor latency adds its own steps.
The loops are designed for up to DESIGN_DELAY in total (Jacobi order and 20 ms of latency, or
Gauss-Seidel and 30 ms) as the factor z^-n on the zero-order-hold discretisation of each plant.

Plant models, from the vehicle's parameters (vehicles/reference.toml; masses at the axles, as in
plant/model.py):
- wheel speed: the wheel alone, J = m_w r^2 / 2, viscous drive friction b_w: a wheel in the air,
  or slipping (the ground's force then does not depend on its speed), is the lightest plant the
  loop meets, the one it must stay stable on (the zero-delay gains, tuned on a gripping wheel,
  made it oscillate at up to 17 rad/s); checked also with its share of the vehicle's mass at the
  rim, J = m_w r^2 / 2 + (M / 6) r^2 (a wheel that grips: 13 times heavier, a slower loop, 2.6
  rad/s, less torque against a load than the zero-delay gains gave). Two gain schedules between
  the two were tried (by the wheel's speed against the others', by how long its error keeps its
  sign) and did no better: a free wheel only shows once it oscillates;
- bend: the front module and its wheels about the middle axle, J = (m_m + 2 m_w) l^2 + I_module,
  l the retracted spacing, b_bend; checked also extended (l + 0.2 m) and at half the inertia
  (the rest of the vehicle swinging against the front when only its wheels are on the ground);
- extension: the outer module and its wheels against the rest of the vehicle, the reduced mass
  m (M - m) / M (the lightest the drive sees), b_ext; checked also against a held vehicle (m).

The regulators are those of controller/pid.py: u = kp e + ki T sum(e) + kd (rate task - measured
rate), the integral summed before it is used (ki T z / (z - 1)), the rate measured at the same
instant as the position. Each loop's gains come from one crossover frequency wc: the wheel PI
puts its zero at wc / 4; the position PIDs put the PD zero at wc / 2.5 and the PI zero at
wc / 8. wc is the largest that keeps the stated phase margin at DESIGN_DELAY.

`python -m controller.loop_design` prints the gains (what controllers/situational.toml holds) and
the margins at each delay, for the nominal and the bounding plants."""
from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import signal

from interface.vehicle import outer_module_mass, vehicle_mass, wheel_spin_inertia

from .settings import Gains

PERIOD = 0.01                # [s] the control period the loops are designed at
DESIGN_DELAY = 3             # [periods] the worst total delay designed for (30 ms)
PHASE_MARGIN_DEG = 45.0      # at DESIGN_DELAY, on each loop's design model
WHEEL_PI_ZERO = 4.0          # the PI zero at wc / this
PD_ZERO = 2.5                # the PD zero at wc / this
PI_ZERO = 8.0                # the PI zero at wc / this


@dataclass(frozen=True)
class PlantModel:
    """An inertia with viscous friction: u -> rate 1 / (J s + b); -> position 1 / (s (J s + b))."""
    name: str
    inertia: float           # [kg m^2] or [kg]
    damping: float           # [N m s/rad] or [N s/m]
    position: bool           # True: the loop regulates the position, with rate feedback


@dataclass(frozen=True)
class Margins:
    phase_deg: float         # phase margin (the smallest over the gain crossovers)
    gain_db: float           # gain margin (the smallest over the phase crossovers; inf if none)
    crossover: float         # [rad/s] the gain crossover with the smallest phase margin


def plant_models(params: Mapping[str, Mapping[str, Any]]) -> dict[str, list[PlantModel]]:
    """The design model of each loop first (the one with the least inertia the loop must stay
    stable on: the fastest), then the others it is checked on."""
    v = params["vehicle"]
    r, mm = v["wheel_radius"], v["module_mass"]
    total, spin = vehicle_mass(v), wheel_spin_inertia(v)
    module_pitch = mm * (v["module_length"] ** 2 + v["module_height"] ** 2) / 12.0
    outer = outer_module_mass(v)
    bend = outer * v["axle_spacing"] ** 2 + module_pitch
    bend_extended = outer * (v["axle_spacing"] + v["extension_max"]) ** 2 + module_pitch
    gripping = PlantModel("wheel with its share of the vehicle", spin + total / 6 * r ** 2, v["wheel_damping"], False)
    free = PlantModel("wheel alone (in the air, or slipping)", spin, v["wheel_damping"], False)
    return {
        "wheel": [free, gripping],
        "bend": [PlantModel("front module, retracted", bend, v["bend_damping"], True),
                 PlantModel("front module, extended", bend_extended, v["bend_damping"], True),
                 PlantModel("half that (the rest swinging against it)", bend / 2, v["bend_damping"], True)],
        "extension": [PlantModel("outer module against the vehicle (reduced mass)", outer * (total - outer) / total,
                                 v["extension_damping"], True),
                      PlantModel("outer module against a held vehicle", outer, v["extension_damping"], True)],
    }


def gains_for(model: PlantModel, crossover: float) -> Gains:
    """The regulator shape of the loop's kind, scaled to put the gain crossover near `crossover`
    on `model` (the exact crossover comes from the discrete loop)."""
    J, wc = model.inertia, crossover
    if not model.position:
        kp = J * wc                          # |kp / (J j wc)| = 1
        return Gains(kp=kp, ki=kp * wc / WHEEL_PI_ZERO, kd=0.0)
    kd = J * wc / math.hypot(1.0, 1.0 / PD_ZERO)   # |kd j wc + kp| / (J wc^2) = 1
    kp = kd * wc / PD_ZERO
    return Gains(kp=kp, ki=kp * wc / PI_ZERO, kd=kd)


def loop(model: PlantModel, gains: Gains, delay: int, period: float = PERIOD):
    """The open loop, broken at the drive's input, as a function of z = exp(j w T)."""
    J, b, T = model.inertia, model.damping, period
    rate = signal.cont2discrete(([1.0], [J, b]), T, method="zoh")
    num_v, den_v = np.ravel(rate[0]), rate[1]
    if model.position:
        pos = signal.cont2discrete(([1.0], [J, b, 0.0]), T, method="zoh")
        num_p, den_p = np.ravel(pos[0]), pos[1]

    def L(z: np.ndarray) -> np.ndarray:
        pi = gains.kp + gains.ki * T * z / (z - 1.0)
        if model.position:
            out = pi * np.polyval(num_p, z) / np.polyval(den_p, z) + gains.kd * np.polyval(num_v, z) / np.polyval(den_v, z)
        else:
            out = pi * np.polyval(num_v, z) / np.polyval(den_v, z)
        return out * z ** (-delay)
    return L


def margins(model: PlantModel, gains: Gains, delay: int, period: float = PERIOD) -> Margins:
    return margins_of(loop(model, gains, delay, period), period)


def margins_of(L, period: float = PERIOD) -> Margins:
    """The margins of an open loop L(z) (a function of z = exp(j w T))."""
    w = np.logspace(-2, math.log10(math.pi / period * 0.999), 4000)
    Lw = L(np.exp(1j * w * period))
    magnitude, phase = np.abs(Lw), np.unwrap(np.angle(Lw))
    pm, wc = math.inf, math.nan
    for i in np.nonzero(np.diff(np.sign(magnitude - 1.0)))[0]:
        margin = math.degrees(phase[i] + math.pi) % 360.0
        margin = margin - 360.0 if margin > 180.0 else margin
        if margin < pm:
            pm, wc = margin, float(w[i])
    gm = math.inf   # how far the gain may rise: the phase crossings of -180 deg (mod 360) above the crossover
    shifted = (phase + math.pi) / (2 * math.pi)
    for i in np.nonzero(np.diff(np.floor(shifted)))[0]:
        if w[i] > wc:
            gm = min(gm, -20.0 * math.log10(magnitude[i]))
    return Margins(phase_deg=pm, gain_db=gm, crossover=wc)


def stable(model: PlantModel, gains: Gains, delay: int, period: float = PERIOD) -> bool:
    """The closed loop's poles inside the unit circle (the test margins alone cannot give)."""
    J, b, T = model.inertia, model.damping, period
    rate = signal.cont2discrete(([1.0], [J, b]), T, method="zoh")
    nv, dv = np.ravel(rate[0]), np.ravel(rate[1])
    # C(z) = (kp (z - 1) + ki T z) / (z - 1); the loop numerator and denominator as polynomials
    pi_num, pi_den = np.array([gains.kp + gains.ki * T, -gains.kp]), np.array([1.0, -1.0])
    if model.position:
        pos = signal.cont2discrete(([1.0], [J, b, 0.0]), T, method="zoh")
        npos, dpos = np.ravel(pos[0]), np.ravel(pos[1])
        num = np.polyadd(np.polymul(np.polymul(pi_num, npos), dv),
                         gains.kd * np.polymul(np.polymul(nv, dpos), pi_den))
        den = np.polymul(np.polymul(pi_den, dpos), dv)
    else:
        num, den = np.polymul(pi_num, nv), np.polymul(pi_den, dv)
    characteristic = np.polyadd(np.polymul(den, np.r_[1.0, np.zeros(delay)]), num)
    return bool(np.all(np.abs(np.roots(np.trim_zeros(characteristic, "f"))) < 1.0))


def design(model: PlantModel, delay: int = DESIGN_DELAY, phase_margin_deg: float = PHASE_MARGIN_DEG,
           period: float = PERIOD) -> Gains:
    """The gains with the highest crossover that keeps `phase_margin_deg` at `delay` periods."""
    low, high = 1e-3, math.pi / period
    for _ in range(40):
        wc = math.sqrt(low * high)
        g = gains_for(model, wc)
        ok = stable(model, g, delay, period) and margins(model, g, delay, period).phase_deg >= phase_margin_deg
        low, high = (wc, high) if ok else (low, wc)
    return rounded(gains_for(model, low))


def rounded(g: Gains) -> Gains:
    """Three significant digits, as the settings file holds them."""
    def r3(x: float) -> float:
        return float(f"{x:.3g}")
    return Gains(kp=r3(g.kp), ki=r3(g.ki), kd=r3(g.kd))


def designed_gains(params: Mapping[str, Mapping[str, Any]]) -> dict[str, Gains]:
    """The gains of each loop, designed on its design model (the first of plant_models)."""
    return {name: design(models[0]) for name, models in plant_models(params).items()}


# -- the heading loop (controller/heading.py) ---------------------------------------------------
# Its command is a turn rate u [rad/s]: the left wheels' ground speed task lowered by u track / 2,
# the right ones' raised by as much. Skid steering turns the vehicle at eta u, eta <= 1 (1: the
# wheels roll without slip, the kinematic limit; the wheels that scrub sideways make it less).
# Plant: the closed wheel speed loop (its design delay inside) on the gripping wheel, times eta,
# integrated to a heading; the gyro that measures it is delayed as the wheel speeds are. The
# regulator is a PI on the heading error (u = kp e + ki T sum(e)), its zero at wc / HEADING_PI_ZERO,
# designed at HEADING_EFFICIENCY and checked from half of it to three times.
# The plant's skid steering is far from kinematic: the regularised friction holds the wheels
# sideways like a stiff damper, and turning the vehicle makes the front and rear pairs slide
# sideways. Measured on a 10 deg side slope at friction 0.5, all six wheels driven, 0.3 m/s: a
# steady turn rate task of 0.019 rad/s turns the vehicle at 0.0011 rad/s, eta 0.06. With fewer
# wheels on the ground (a module lifted) fewer scrub, and eta rises: the design takes 0.1, and
# keeps the loop stable to eta 0.3 (3 deg of phase margin left there at 30 ms); at eta 1 (wheels
# that do not scrub) it would not be.
HEADING_EFFICIENCY = 0.1
HEADING_PI_ZERO = 6.0
HEADING_GAIN_MARGIN_DB = 10.0  # and this much gain margin at DESIGN_DELAY: the closed wheel loop's peak near
                               # its own crossover makes a second gain crossover there
HEADING_EFFICIENCIES = (0.05, 0.1, 0.2, 0.3)   # checked at these


@functools.lru_cache(maxsize=4)
def _wheel_design(model: PlantModel) -> Gains:
    return design(model)


def heading_polynomials(params: Mapping[str, Mapping[str, Any]], gains: Gains, delay: int, efficiency: float = 1.0,
                        period: float = PERIOD) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator in z of the heading loop, broken at the turn rate command."""
    free, wheel = plant_models(params)["wheel"]          # the wheel loop is designed on the free wheel
    wg = _wheel_design(free)                             # and here closed on the gripping one
    rate = signal.cont2discrete(([1.0], [wheel.inertia, wheel.damping]), period, method="zoh")
    nv, dv = np.ravel(rate[0]), np.ravel(rate[1])
    pi_den = np.array([1.0, -1.0])
    wheel_pi = np.array([wg.kp + wg.ki * period, -wg.kp])
    heading_pi = np.array([gains.kp + gains.ki * period, -gains.kp])
    # the true wheel speed over its task: C P / (1 + C P z^-n), times z^n over z^n
    closed_den = np.polyadd(np.polymul(np.polymul(pi_den, dv), np.r_[1.0, np.zeros(delay)]), np.polymul(wheel_pi, nv))
    closed_num = np.polymul(wheel_pi, nv)
    # the gyro's z^-n cancels the z^n; the heading integrated as the controller does, T z / (z - 1)
    num = efficiency * np.polymul(np.polymul(heading_pi, closed_num), [period, 0.0])
    den = np.polymul(np.polymul(pi_den, closed_den), pi_den)
    return num, den


def heading_margins(params: Mapping[str, Mapping[str, Any]], gains: Gains, delay: int, efficiency: float = 1.0,
                    period: float = PERIOD) -> Margins:
    num, den = heading_polynomials(params, gains, delay, efficiency, period)
    return margins_of(lambda z: np.polyval(num, z) / np.polyval(den, z), period)


def heading_stable(params: Mapping[str, Mapping[str, Any]], gains: Gains, delay: int, efficiency: float = 1.0,
                   period: float = PERIOD) -> bool:
    num, den = heading_polynomials(params, gains, delay, efficiency, period)
    characteristic = np.polyadd(den, num)
    return bool(np.all(np.abs(np.roots(np.trim_zeros(characteristic, "f"))) < 1.0))


def heading_gains_for(crossover: float) -> Gains:
    kp = crossover / HEADING_EFFICIENCY      # |kp eta / (j wc)| = 1
    return Gains(kp=kp, ki=kp * crossover / HEADING_PI_ZERO, kd=0.0)


def design_heading(params: Mapping[str, Mapping[str, Any]], delay: int = DESIGN_DELAY,
                   phase_margin_deg: float = PHASE_MARGIN_DEG) -> Gains:
    """The heading PI with the highest crossover that keeps `phase_margin_deg` and
    HEADING_GAIN_MARGIN_DB at `delay`."""
    low, high = 1e-2, math.pi / PERIOD
    for _ in range(40):
        wc = math.sqrt(low * high)
        g = heading_gains_for(wc)
        m = heading_margins(params, g, delay, HEADING_EFFICIENCY)
        ok = heading_stable(params, g, delay, HEADING_EFFICIENCY) and m.phase_deg >= phase_margin_deg and m.gain_db >= HEADING_GAIN_MARGIN_DB
        low, high = (wc, high) if ok else (low, wc)
    return rounded(heading_gains_for(low))


def heading_report(params: Mapping[str, Mapping[str, Any]], gains: Gains | None = None) -> str:
    g = gains or design_heading(params)
    lines = [f"[pid.heading]  kp = {g.kp:g}  ki = {g.ki:g}  kd = {g.kd:g}  (turn rate [rad/s] per heading error [rad])"]
    for efficiency in HEADING_EFFICIENCIES:
        lines.append(f"  skid steering efficiency {efficiency:g}:")
        for delay in range(DESIGN_DELAY + 1):
            m = heading_margins(params, g, delay, efficiency)
            verdict = "stable" if heading_stable(params, g, delay, efficiency) else "UNSTABLE"
            lines.append(f"    delay {delay * PERIOD * 1e3:4.0f} ms: phase margin {m.phase_deg:6.1f} deg, "
                         f"gain margin {m.gain_db:6.1f} dB, crossover {m.crossover:6.2f} rad/s, {verdict}")
    return "\n".join(lines)


def report(params: Mapping[str, Mapping[str, Any]], gains: Mapping[str, Gains] | None = None) -> str:
    gains = gains or designed_gains(params)
    lines = [f"period {PERIOD} s; designed for {PHASE_MARGIN_DEG:g} deg phase margin at {DESIGN_DELAY * PERIOD * 1e3:g} ms "
             "of delay on the design model (first of each loop)", ""]
    for name, models in plant_models(params).items():
        g = gains[name]
        lines.append(f"[pid.{name}]  kp = {g.kp:g}  ki = {g.ki:g}  kd = {g.kd:g}")
        for model in models:
            lines.append(f"  {model.name}: J = {model.inertia:.4g}, b = {model.damping:g}")
            for delay in range(DESIGN_DELAY + 1):
                m = margins(model, g, delay)
                verdict = "stable" if stable(model, g, delay) else "UNSTABLE"
                lines.append(f"    delay {delay * PERIOD * 1e3:4.0f} ms: phase margin {m.phase_deg:6.1f} deg, "
                             f"gain margin {m.gain_db:6.1f} dB, crossover {m.crossover:6.1f} rad/s, {verdict}")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    from interface.vehicle import load_vehicle
    print(report(load_vehicle()))
    print(heading_report(load_vehicle()))
