"""The Plant: the vehicle model behind the step interface of docs/design.md."""
from __future__ import annotations

import math
import operator

import numpy as np

from interface.config import ConfigError
from interface.scenario import Scenario
from interface.signals import COMMAND_NAMES, GROUND_TRUTH_NAMES, PLANT_OUTPUTS, SENSOR_NAMES

from . import model as m
from .exudyn_build import exu
from .latency import SensorDelay
from .surface import Surface, mesh_from_relief
from .terrain import Profile

# A coordinate beyond this [m or rad], or the base moving faster than this [m/s] (the vehicle
# cruises at 0.3 m/s; no drive or fall here comes near it), means the solver has diverged.
DIVERGED = 1e4
DIVERGED_SPEED = 20.0
# Relative tolerance for dt being a whole number of integrator steps.
STEP_TOLERANCE = 1e-9
# A body sphere's contact is computed only while it is closer to the terrain than this plus
# twice the distance the fastest sphere moves in an exchange step [m].
BODY_CONTACT_MARGIN = 0.03
# A module's clearance is found exactly only where a cheap lower bound (its lowest body sphere
# above the highest terrain within this window [m] along x) is under BODY_CLEARANCE_BOUND [m],
# which is above any gate distance up to body speeds of 3.5 m/s at 10 ms exchange steps.
BODY_CLEARANCE_WINDOW = 0.2
BODY_CLEARANCE_BOUND = 0.1
# A bound this much [m] above the gate's distance rules out contact even against the rounding
# of the exact clearance.
CLEARANCE_ROUNDING = 1e-9
# The coarse integrator step ([solver].coarse_step_factor) is taken only where a 2.5 ms step
# buys no accuracy (tests/test_plant.py): no wheel nearer than this [m], plus twice its travel in
# a coarse step, to a terrain edge or corner, or to the ground without touching it;
COARSE_MARGIN = 0.005
# every touching wheel slipping by less than this fraction of the friction's proportional zone
# (in the zone the friction acts as a linear damper, beyond it the wheel spins);
SLIP_FRACTION = 0.5
# no wheel torque asking for more than this fraction of the friction force its normal force gives;
TRACTION_FRACTION = 0.5
# no drive command changed by more than this fraction of its limit since the last exchange step;
COMMAND_JUMP = 0.02
# no joint moving faster than this [m/s or rad/s] within this distance [m or rad], plus twice its
# travel in a coarse step, of a stop.
STOP_RATE = 0.01
STOP_MARGIN = {"linear": 0.005, "angular": 0.02}
# The yaw-rate gyro's noise stream, beside [sensors].seed.
GYRO_STREAM = 1
# Where the commands and the traction allow the coarse step but the state does not (a wheel near
# an edge or a corner, one about to land or slipping, a joint moving into its stop), the
# integrator steps half the coarse step at once (at a coarse_step_factor of at least 4): over the
# obstacles of tests/test_plant.py as close to the 10x finer step as 2.5 ms (at most 4.0 mm
# against 3.6, the ditch with spinning wheels). On the standard course that takes 1072 of the
# 3390 exchange steps at 2.5 ms to 5 ms; with the Jacobian reused at 5 ms (_newton_jacobian),
# 17 % fewer Jacobians, 5 % fewer Newton and 8 % fewer discontinuous iterations (CPU 0.95 to 0.98
# of before in three benchmark runs at load 4-5). The traction and body contact at 5 ms too was
# 7.8 mm off on the step (wheels pushing into its corner).
# The wheels' friction zone is [solver].friction_holding_zone while the vehicle stands still: from
# when every wheel's centre and rim (relative to its module) are slower than HOLD_ENTER_SPEED
# [m/s] until one is faster than HOLD_LEAVE_SPEED. Regularised friction lets a held wheel creep
# at zone * tan(slope) / mu: 1.2 cm/s at 10 deg, friction 0.3 and the rolling zone of 0.02 m/s,
# above the standing-still speed, so a standing vehicle enters the holding zone on any slope it
# can stand on at friction 0.3 (up to 15 deg: 1.8 cm/s).
HOLD_ENTER_SPEED = 0.025
HOLD_LEAVE_SPEED = 0.05
OUTPUT_NAMES = SENSOR_NAMES + GROUND_TRUTH_NAMES  # the order _measure computes them in
assert len(OUTPUT_NAMES) == len(PLANT_OUTPUTS)
WHEEL_SPEEDS = operator.itemgetter(*m.WHEELS)  # from the coordinate velocities
COMMAND_INDEX = {name: index for index, name in enumerate(COMMAND_NAMES)}
# per command (order of COMMAND_NAMES): the tree link it drives and the sign that turns it into
# the joint coordinate's convention
DRIVES = list(zip(m.DRIVE_LINKS, m.DRIVE_SIGNS.tolist()))


class PlantError(RuntimeError):
    """The simulation cannot go on (the solver diverged or failed); says at what time."""


def _raise_interrupt(error: BaseException) -> None:
    """A Ctrl-C (or any KeyboardInterrupt) that arrived during a solve: Exudyn hands it back
    wrapped in a SystemError ("returned a result with an exception set"); it is no failed step."""
    chain = []
    while error is not None and error not in chain:
        if isinstance(error, KeyboardInterrupt):
            raise error
        chain.append(error)
        error = error.__cause__ or error.__context__


def pitch_roll(rotation) -> tuple[float, float]:
    """Pitch (nose up > 0) and roll (right side down > 0) of a body frame (rotation matrix,
    rows indexable as rotation[i][j]), as a two-axis inclinometer measures them against gravity."""
    return (math.atan2(rotation[2][0], math.hypot(rotation[0][0], rotation[1][0])),
            math.atan2(rotation[2][1], rotation[2][2]))


class Kinematics:
    """Poses of the modules and wheel centres from the tree's joint coordinates (the same
    chain as plant.model builds), in closed form: this runs twice per exchange step, so on
    plain floats (numpy costs more than it saves on 3-vectors)."""

    def __init__(self, vehicle: dict):
        self.spacing = vehicle["axle_spacing"]
        self.half_track = vehicle["track"] / 2.0

    def frames(self, q) -> tuple[list, list]:
        """Axle centres [x, y, z] and rotations (rows) of front, middle, rear module, as
        floats, from the joint coordinates q (any sequence of floats)."""
        cz, sz = math.cos(q[3]), math.sin(q[3])
        cy, sy = math.cos(q[4]), math.sin(q[4])
        cx, sx = math.cos(q[5]), math.sin(q[5])
        cz_sy, sz_sy = cz * sy, sz * sy
        r_mid = [[cz * cy, cz_sy * sx - sz * cx, cz_sy * cx + sz * sx],   # Rz Ry Rx
                 [sz * cy, sz_sy * sx + cz * cx, sz_sy * cx - cz * sx],
                 [-sy, cy * sx, cy * cx]]
        cb, sb = math.cos(q[m.BEND]), math.sin(q[m.BEND])
        # the front module's axis, r_mid Ry(bend) e_x, through numpy's product, which fuses
        # multiply-adds: the point velocities are position differences over 1e-6, so the
        # last bit of the front axle's position shows in its wheels' damping forces
        front_x, front_y, front_z = np.dot(np.array(r_mid), np.array([cb, 0.0, -sb])).tolist()
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r_mid
        r_front = [[front_x, r01, r00 * sb + r02 * cb], [front_y, r11, r10 * sb + r12 * cb],
                   [front_z, r21, r20 * sb + r22 * cb]]
        x, y, z = q[0], q[1], q[2]
        front_reach, rear_reach = self.spacing + q[m.FRONT], q[m.REAR] - self.spacing
        axles = [[x + front_x * front_reach, y + front_y * front_reach, z + front_z * front_reach],
                 [x, y, z],
                 [x + r00 * rear_reach, y + r10 * rear_reach, z + r20 * rear_reach]]
        return axles, [r_front, r_mid, r_mid]

    def wheel_centres(self, axles: list, rotations: list) -> list:
        """Wheel centres (x, z) in wheel order (left, +y, before right on each axle)."""
        centres = []
        for (x, _, z), rotation in zip(axles, rotations):
            across_x, across_z = self.half_track * rotation[0][1], self.half_track * rotation[2][1]
            centres += [(x + across_x, z + across_z), (x - across_x, z - across_z)]
        return centres

    def wheel_centres_3d(self, axles: list, rotations: list) -> list:
        """Wheel centres [x, y, z] in wheel order."""
        centres = []
        for axle, rotation in zip(axles, rotations):
            across = [self.half_track * rotation[k][1] for k in range(3)]
            centres += [[c + a for c, a in zip(axle, across)], [c - a for c, a in zip(axle, across)]]
        return centres


def body_yaw_rate(q: list, q_t: list) -> float:
    """Angular speed of the middle module about its own z axis (what a yaw-rate gyro on it
    measures), from the base's yaw, pitch, roll coordinates (Rz Ry Rx) and their rates."""
    return q_t[3] * math.cos(q[4]) * math.cos(q[5]) - q_t[4] * math.sin(q[5])


class Plant:
    """The vehicle on the scenario's terrain; see docs/design.md for the interface."""

    def __init__(self, scenario: Scenario):
        self._source = scenario.source
        self._params = scenario.params
        vehicle, sensors, solver = (scenario.params[k] for k in ("vehicle", "sensors", "solver"))
        self._vehicle, self._sensors, self._solver_params = vehicle, sensors, solver
        self._profile_points = np.asarray(scenario.profile, dtype=float)
        self._profile = Profile(self._profile_points)
        # a 3D terrain (a cross slope, angled obstacles, a heightmap) is queried on its mesh;
        # an extruded one keeps the profile's 2D queries
        relief = scenario.relief
        mesh = mesh_from_relief(relief) if relief is not None else None
        self._surface = Surface(*mesh) if mesh is not None else None
        self._relief = relief
        self._kinematics = Kinematics(vehicle)
        # rangefinders 1-3: module (front, front, rear), mount along its axis, beam in its frame
        angles = np.radians([sensors[f"range_{i}_angle_deg"] for i in (1, 2, 3)])
        # (module, mount, beam x, beam z) per rangefinder, as floats for _measure
        self._rangefinders = list(zip((0, 0, 2), [sensors[f"range_{i}_mount_x"] for i in (1, 2, 3)],
                                      np.cos(angles).tolist(), (-np.sin(angles)).tolist()))
        self._rng = np.random.default_rng(sensors["seed"])
        # the gyro (beyond the paper) draws from a stream of its own: the other sensors' noise
        # stays what it was without it
        self._gyro_rng = np.random.default_rng([sensors["seed"], GYRO_STREAM])
        self._step = solver["step_size"]
        self._coarse_factor = solver["coarse_step_factor"]
        self._coarse_step = self._coarse_factor * self._step
        self.coarse_exchange_steps = 0  # exchange steps integrated at the coarse step
        self.edge_exchange_steps = 0  # and at half of it (see the note above HOLD_ENTER_SPEED)
        self._edge_factor = self._coarse_factor // 2 if self._coarse_factor >= 4 else 1
        # (link, lower and upper limit, margin) of each joint stop
        self._stops = [(link, lower, upper, STOP_MARGIN["angular" if link == m.BEND else "linear"])
                       for link, lower, upper, _, _ in m.joint_stops(vehicle)]
        self._sensor_delay = SensorDelay(sensors["latency"], self._step, scenario.source)

        self._container = exu.SystemContainer()
        self._mbs = self._container.AddSystem()
        self._model = m.build(self._mbs, scenario.params, self._profile_points, scenario.friction, mesh=mesh,
                              cross_slope=relief.cross_slope if relief is not None else 0.0)
        self._body_spheres = self._model.body_spheres.tolist()
        self._mbs.Assemble()
        self._settings = self._simulation_settings()
        self._solver = None
        self._implicit = solver["integrator"] == "GeneralizedAlpha"
        # the implicit solver's last Newton Jacobian, its step size, and whether the exchange step
        # under way may take it instead of a new one (see _newton_jacobian)
        self._jacobian, self._jacobian_step, self._jacobian_reusable = None, None, False
        self.rescued_steps = 0  # exchange steps the explicit rescue integrated
        self._body_contact_spheres = (False,) * len(self._model.body_markers)  # which are in contact sets
        self._commands = [0.0] * len(COMMAND_NAMES)  # as saturated, order of COMMAND_NAMES
        self._previous_commands = list(self._commands)
        self._drive_limits = self._model.drive_limits.tolist()
        self._command_jumps = (COMMAND_JUMP * self._model.drive_limits).tolist()
        self._steps_done = 0
        self._closed = False
        self._holding = False  # whether the wheels' friction has the holding zone (see HOLD_ENTER_SPEED)
        self._outputs = self._delay_sensors(self._measure())

    # -- the step interface -------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._steps_done * self._step

    def set_inputs(self, inputs: dict[str, float]) -> None:
        if inputs.keys() == COMMAND_INDEX.keys():  # every command, as the closed loop gives them: at once
            values = [float(inputs[name]) for name in COMMAND_NAMES]
            if math.isfinite(sum(values)):  # else the loop below names the one that is not finite
                self._commands = [min(max(value, -limit), limit) for value, limit in zip(values, self._drive_limits)]
                return
        for name, value in inputs.items():
            index = COMMAND_INDEX.get(name)
            if index is None:
                raise KeyError(f"unknown plant input {name!r} (expected one of {', '.join(COMMAND_NAMES)})")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"plant input {name!r} must be finite, got {value!r}")
            limit = self._drive_limits[index]
            self._commands[index] = min(max(value, -limit), limit)

    def advance(self, dt: float) -> None:
        steps = round(dt / self._step)
        if steps < 1 or abs(steps * self._step - dt) > STEP_TOLERANCE * max(dt, self._step):
            raise ConfigError(self._source, "solver.step_size",
                              f"the exchange step {dt!r} s must be a whole multiple of the integrator step "
                              f"{self._step!r} s")
        self._apply_commands()
        self._gate_body_contact(dt)
        self._model.contacts[0].frictionProportionalZone = self._friction_zone()
        start_time, end_time = self.time, (self._steps_done + steps) * self._step
        if self._solver is None:
            self._start_solver(start_time, end_time)
        start_state = self._mbs.systemData.GetSystemState()
        commands = list(self._commands)
        # the explicit integrators stay at their step: a coarser one is beyond their stability
        factor = self._quiet_factor
        if not (self._implicit and factor > 1 and not self.body_contact_on and steps % factor == 0
                and self._commands_steady(commands)):
            factor = 1
        coarse = factor == self._coarse_factor > 1
        self._previous_commands = commands
        if self._implicit:  # SolveSteps starts at this step size (and returns to it after a reduction)
            self._solver.it.maxStepSize = factor * self._step
            self._solver.newton.relativeTolerance = self._solver_params[
                "coarse_newton_relative_tolerance" if coarse else "newton_relative_tolerance"]
        self.coarse_exchange_steps += coarse
        self.edge_exchange_steps += factor == self._edge_factor > 1 and not coarse
        self._jacobian_reusable = factor > 1
        if not self._solve(self._solver, self._settings, start_time, end_time):
            if not self._implicit:
                raise PlantError(f"solver diverged between t = {start_time:.4f} s and {end_time:.4f} s")
            self._rescue(start_state, start_time, end_time)
        self._steps_done += steps
        self._outputs = self._delay_sensors(self._measure())

    @property
    def body_contact_on(self) -> bool:
        """Whether any module's body spheres are in the contact computation."""
        return any(self._body_contact_spheres)

    def _gate_body_contact(self, dt: float) -> None:
        """Body spheres cost a tree-marker update each per right-hand side and per contact
        search: a body sphere is in the contact sets only while it is near the terrain (as last
        measured). When that changes, the system is assembled again and the implicit solver
        restarts from the current state, as after a rescue."""
        reach = BODY_CONTACT_MARGIN + 2 * self._body_speed * dt
        near = []
        for bound, count, centres in self._body_clearances:
            if centres is None or bound > reach + CLEARANCE_ROUNDING:  # the bound decides for every sphere
                near += [bound < reach] * count
            else:
                radius = self._model.body_radius
                near += [self._profile.distance([centre]) - radius < reach for centre in centres]
        near = tuple(near)
        if near == self._body_contact_spheres:
            return
        state = self._mbs.systemData.GetSystemState()
        if self._solver is not None:
            self._solver.FinalizeSolver(self._mbs, self._settings)
            self._solver = None
        m.set_body_contact(self._model, near)
        self._mbs.Assemble()  # resets the state to the initial one: put the current one back
        for configuration in (exu.ConfigurationType.Initial, exu.ConfigurationType.Current):
            self._mbs.systemData.SetSystemState(state, configuration)
        self._body_contact_spheres = near

    def _body_clearances_and_speed(self, axles: list, rotations: list, axles_ahead: list, rotations_ahead: list,
                                   eps: float) -> tuple[list, float]:
        """Per module, a lower bound of its body spheres' clearances (their distance to the
        terrain less their radius), their number, and their centres (x, z) where the bound is
        under BODY_CLEARANCE_BOUND (None above it: the bound is taken for each); and the speed
        of the fastest body sphere, from the frames now and eps along the velocity. The gate
        finds a sphere's exact clearance only where the bound does not already rule out contact:
        on the standard course 12565 of them instead of the 38955 that were found here before."""
        spheres, radius = self._body_spheres, self._model.body_radius
        clearances, step_sq = [], 0.0
        for (x, _, z), rotation, (x_ahead, _, z_ahead), rotation_ahead in zip(axles, rotations, axles_ahead,
                                                                            rotations_ahead):
            axis_x, axis_z = rotation[0][0], rotation[2][0]
            # a lower bound first: terrain within BODY_CLEARANCE_WINDOW along x of the spheres is
            # no higher than max_height, terrain beyond is at least the window away
            reach_x, reach_z = abs(spheres[-1] * axis_x), abs(spheres[-1] * axis_z)
            lowest = z - reach_z - self._profile.max_height(x - reach_x - BODY_CLEARANCE_WINDOW,
                                                             x + reach_x + BODY_CLEARANCE_WINDOW)
            bound = min(BODY_CLEARANCE_WINDOW, lowest) - radius
            centres = None if bound >= BODY_CLEARANCE_BOUND else [(x + along * axis_x, z + along * axis_z)
                                                                   for along in spheres]
            clearances.append((bound, len(spheres), centres))
            # a module's point velocities are affine along its axis: an end sphere is its fastest
            for along in (spheres[0], spheres[-1]):
                step_x = (x_ahead + along * rotation_ahead[0][0]) - (x + along * axis_x)
                step_z = (z_ahead + along * rotation_ahead[2][0]) - (z + along * axis_z)
                step_sq = max(step_sq, step_x * step_x + step_z * step_z)
        return clearances, math.sqrt(step_sq) / eps

    def _measure_on_surface(self, q: list, q_t: list, axles: list, rotations: list, axles_ahead: list,
                            rotations_ahead: list, eps: float) -> list:
        """On a 3D terrain: the wheels' normal forces, what the body-contact gate needs and
        whether the next step may be coarse, against the mesh."""
        wheels = self._kinematics.wheel_centres_3d(axles, rotations)
        wheel_velocities = [[(ahead - now) / eps for now, ahead in zip(centre, centre_ahead)] for centre, centre_ahead
                            in zip(wheels, self._kinematics.wheel_centres_3d(axles_ahead, rotations_ahead))]
        self._wheel_loads = self._surface.normal_forces(wheels, wheel_velocities, self._vehicle["wheel_radius"],
                                                        self._model.contact_stiffness, self._model.contact_damping)
        spheres, radius = self._body_spheres, self._model.body_radius
        centres = [[axle[k] + along * rotation[k][0] for k in range(3)] for axle, rotation in zip(axles, rotations)
                   for along in spheres]
        # nearer than the bound: exact; else the bound (a lower one), as on the profile
        distances = self._surface.distances(centres, radius + BODY_CLEARANCE_BOUND)
        clearances = [(distance - radius, 1, None) for distance in distances]  # per sphere, as the gate takes them
        step_sq = 0.0
        for axle, rotation, axle_ahead, rotation_ahead in zip(axles, rotations, axles_ahead, rotations_ahead):
            for along in (spheres[0], spheres[-1]):  # an end sphere is a module's fastest
                step = [(axle_ahead[k] + along * rotation_ahead[k][0]) - (axle[k] + along * rotation[k][0])
                        for k in range(3)]
                step_sq = max(step_sq, sum(d * d for d in step))
        self._body_clearances, self._body_speed = clearances, math.sqrt(step_sq) / eps
        self._update_holding(wheel_velocities, q_t)
        quiet = self._is_quiet_on_surface(q, q_t, rotations, wheels, wheel_velocities)
        self._quiet_factor = self._coarse_factor if quiet else self._edge_factor
        return list(self._wheel_loads)

    def _is_quiet_on_surface(self, q: list, q_t: list, rotations: list, wheels: list, wheel_velocities: list) -> bool:
        """_is_quiet on a 3D terrain: every wheel clear of it or rolling inside one triangle,
        the tangential speed of its material point at the contact within the slip limit, and
        no joint moving into its stop."""
        radius, dt = self._vehicle["wheel_radius"], self._coarse_step
        speed = max(math.sqrt(sum(v * v for v in velocity)) for velocity in wheel_velocities)
        reach = radius + COARSE_MARGIN + 2.0 * speed * dt
        slip_limit = SLIP_FRACTION * self._friction_zone()
        # the middle module's angular velocity from the base's Rz Ry Rx rates; the bend and the
        # wheels turn about the modules' y axis (the same for every module)
        axis_y, axis_x = [-math.sin(q[3]), math.cos(q[3]), 0.0], [row[0] for row in rotations[1]]
        omega_base = [q_t[3] * (k == 2) + q_t[4] * axis_y[k] + q_t[5] * axis_x[k] for k in range(3)]
        module_y = [row[1] for row in rotations[1]]
        contacts = self._surface.smooth_contacts(wheels, reach)
        self._wheels_clear = [contact is None for contact in contacts]
        for index, (contact, velocity) in enumerate(zip(contacts, wheel_velocities)):
            if contact is False:
                return False
            if contact is None:
                continue
            normal, offset = contact
            if math.sqrt(float(offset @ offset)) > radius:  # near the ground, not on it: about to land
                return False
            spin = q_t[m.WHEELS[index]] + (q_t[m.BEND] if index < 2 else 0.0)
            omega = [omega_base[k] + spin * module_y[k] for k in range(3)]
            arm = (-offset).tolist()  # from the centre to the contact
            material = [velocity[0] + omega[1] * arm[2] - omega[2] * arm[1],
                        velocity[1] + omega[2] * arm[0] - omega[0] * arm[2],
                        velocity[2] + omega[0] * arm[1] - omega[1] * arm[0]]
            along_normal = sum(v * n for v, n in zip(material, normal.tolist()))
            tangential = [v - along_normal * n for v, n in zip(material, normal.tolist())]
            if math.sqrt(sum(v * v for v in tangential)) > slip_limit:
                return False
        return self._joints_clear_of_stops(q, q_t, dt)

    def _update_holding(self, wheel_velocities: list, q_t: list) -> None:
        """Whether the vehicle stands still (HOLD_ENTER_SPEED): every wheel centre and rim slow."""
        fastest = max(max(math.hypot(*velocity) for velocity in wheel_velocities),
                      max(abs(rate) for rate in WHEEL_SPEEDS(q_t)) * self._vehicle["wheel_radius"])
        self._holding = fastest < (HOLD_LEAVE_SPEED if self._holding else HOLD_ENTER_SPEED)

    def _friction_zone(self) -> float:
        """The wheels' regularised friction zone for the next exchange step: the holding one
        while the vehicle stands still (HOLD_ENTER_SPEED), the rolling one otherwise."""
        return self._solver_params["friction_holding_zone" if self._holding else "friction_proportional_zone"]

    def _commands_steady(self, commands: list) -> bool:
        """No drive command jumped since the last exchange step, and no wheel on the ground
        asks for more than a fraction of the traction its normal force gives (a wheel clear of
        the terrain, as _quiet_step_factor found it, only spins)."""
        for value, previous, jump in zip(commands, self._previous_commands, self._command_jumps):
            if abs(value - previous) > jump:
                return False
        traction = TRACTION_FRACTION * self._model.terrain["friction"] * self._vehicle["wheel_radius"]
        # the wheel torques lead the commands
        return all(clear or abs(torque) <= traction * load
                   for torque, load, clear in zip(commands, self._wheel_loads, self._wheels_clear))

    def _quiet_step_factor(self, q: list, q_t: list, wheels: list, wheel_velocities: list) -> int:
        """How many integrator steps the state lets the next exchange step take at once (see
        COARSE_MARGIN and below): the coarse step where every wheel is clear of the terrain or
        rolling on one segment away from its ends, with little slip, and no joint moves into its
        stop; half of it elsewhere."""
        radius, dt = self._vehicle["wheel_radius"], self._coarse_step
        speed = max(math.hypot(vx, vz) for vx, vz in wheel_velocities)  # the fastest wheel's
        reach = radius + COARSE_MARGIN + 2.0 * speed * dt
        slip_limit = SLIP_FRACTION * self._friction_zone()
        pitch_rate = q_t[4]
        contacts = self._profile.smooth_contacts(wheels, reach)
        self._wheels_clear = [contact is None for contact in contacts]
        near_edge = False
        for index, (contact, (vx, vz)) in enumerate(zip(contacts, wheel_velocities)):
            if contact is False:
                near_edge = True
                continue
            if contact is None:
                continue
            direction_x, direction_z, offset_x, offset_z = contact
            if math.hypot(offset_x, offset_z) > radius:  # near the ground, not on it: about to land
                return self._edge_factor
            # the wheel's rotation rate about +y (the motion is in the vertical plane): the
            # middle module's pitch, the bend (front wheels), its own joint
            omega = pitch_rate + q_t[m.WHEELS[index]] + (q_t[m.BEND] if index < 2 else 0.0)
            # the wheel's material point at the contact: centre velocity + omega x (contact - centre)
            slip = (vx - omega * offset_z) * direction_x + (vz + omega * offset_x) * direction_z
            if abs(slip) > slip_limit:
                return self._edge_factor
        if not self._joints_clear_of_stops(q, q_t, dt):
            return self._edge_factor
        return self._edge_factor if near_edge else self._coarse_factor

    def _joints_clear_of_stops(self, q: list, q_t: list, dt: float) -> bool:
        """No joint moving faster than STOP_RATE within its margin (plus twice its travel in dt) of a stop."""
        for link, lower, upper, margin in self._stops:
            position, rate = q[link], q_t[link]
            reach = margin + 2.0 * abs(rate) * dt
            if abs(rate) > STOP_RATE and (position < lower + reach or position > upper - reach):
                return False
        return True

    def _solve(self, solver, settings: exu.SimulationSettings, start_time: float, end_time: float) -> bool:
        # SolveSteps runs (it.endTime - it.startTime) / step size steps from the current state
        solver.it.startTime, solver.it.endTime = start_time, end_time
        try:
            success = solver.SolveSteps(self._mbs, settings)
        except Exception as error:  # Exudyn raises RuntimeError or SystemError when a step fails
            _raise_interrupt(error)
            return False
        q = self._mbs.systemData.GetODE2Coordinates()
        v = self._mbs.systemData.GetODE2Coordinates_t()
        base_speed = math.hypot(v[0], v[1], v[2])
        return (bool(success) and math.isfinite(float(q.sum()) + base_speed)  # a NaN or inf anywhere
                and max(abs(q[0]), abs(q[1]), abs(q[2])) < DIVERGED and base_speed < DIVERGED_SPEED)

    def _rescue(self, start_state: list, start_time: float, end_time: float) -> None:
        """Repeat an exchange step whose implicit Newton iteration failed even at the smallest
        step (it happens where a driven wheel is pushed into a step corner) with the explicit
        midpoint rule at [solver].rescue_step_size; the implicit solver restarts after it."""
        self._solver.FinalizeSolver(self._mbs, self._settings)
        self._solver = None
        self._mbs.systemData.SetSystemState(start_state, exu.ConfigurationType.Initial)
        settings = exu.SimulationSettings()
        settings.SetDictionary(self._settings.GetDictionary())
        ti = settings.timeIntegration
        ti.solverType = exu.DynamicSolverType.ExplicitMidpoint
        ti.startTime, ti.endTime = start_time, end_time
        ti.numberOfSteps = max(1, round((end_time - start_time) / self._solver_params["rescue_step_size"]))
        rescue = exu.MainSolverExplicit()
        if not (rescue.InitializeSolver(self._mbs, settings) and self._solve(rescue, settings, start_time, end_time)):
            raise PlantError(f"solver diverged between t = {start_time:.4f} s and {end_time:.4f} s")
        rescue.FinalizeSolver(self._mbs, settings)
        self.rescued_steps += 1

    def outputs(self) -> dict[str, float]:
        return dict(self._outputs)

    def close(self) -> None:
        if self._closed:
            return
        if self._solver is not None:
            self._solver.FinalizeSolver(self._mbs, self._settings)
        self._container.Reset()
        self._closed = True

    # -- internals -------------------------------------------------------------------------
    def _simulation_settings(self) -> exu.SimulationSettings:
        p = self._solver_params
        settings = exu.SimulationSettings()
        settings.solution.file.write = False
        settings.solution.file.writeInitialValues = False
        settings.solution.sensors.active = False
        settings.show.computationTime = False
        settings.show.statistics = False
        settings.show.globalTimers = False
        ti = settings.timeIntegration
        ti.verboseMode = 0
        # a step whose Newton iteration fails (a contact switching between slip and the
        # regularised zone) is retried with smaller steps inside the same exchange step
        ti.adaptiveStep = True
        ti.newton.relativeTolerance = p["newton_relative_tolerance"]
        ti.generalizedAlpha.spectralRadius = p["spectral_radius"]
        ti.generalizedAlpha.computeInitialAccelerations = True
        if p["integrator"] != "GeneralizedAlpha":
            ti.solverType = getattr(exu.DynamicSolverType, p["integrator"])
        return settings

    def _start_solver(self, start_time: float, first_end: float) -> None:
        """The solver object is set up once (again after a rescue); the first inputs are
        already in place, so the initial accelerations see them."""
        ti = self._settings.timeIntegration
        ti.startTime, ti.endTime = start_time, first_end
        ti.numberOfSteps = round((first_end - start_time) / self._step)
        if start_time > 0:
            self._mbs.systemData.SetSystemState(self._mbs.systemData.GetSystemState(), exu.ConfigurationType.Initial)
        self._solver = exu.MainSolverImplicitSecondOrder() if self._implicit else exu.MainSolverExplicit()
        # the contact Jacobian covers only the active contacts: find them before the first step
        for contact in self._model.contacts:
            contact.UpdateContacts(self._mbs)
        if not self._solver.InitializeSolver(self._mbs, self._settings):
            raise PlantError(f"the solver could not be initialised at t = {start_time:.4f} s")
        if self._implicit:
            self._jacobian, self._jacobian_step = None, None
            self._solver.SetUserFunctionComputeNewtonJacobian(self._mbs, self._newton_jacobian)

    def _newton_jacobian(self, solver, mbs: exu.MainSystem, settings: exu.SimulationSettings) -> None:
        """The Newton Jacobian of the generalized-alpha step, as Exudyn forms it (its
        CSolverImplicitSecondOrderTimeInt::ComputeNewtonJacobian, scaled by beta h^2; the model has
        no constraints and no first-order coordinates), except that the first one an exchange step
        asks for is the last one computed if the step size is the same and the exchange step is
        integrated at the coarse step or half of it: SolveSteps asks for a new one at its start, so
        every coarse exchange step paid a full Jacobian (31 passes of the tree's equations of
        motion by finite differences, more than half of its cost); the modified Newton iteration
        asks again where the old one does not converge fast enough. At half the coarse step the
        reuse took 4 % off the standard course's CPU (6.88 s against 7.20 s, 3 alternating runs
        at load 4-5) with the accuracy test's figures unchanged. Exchange steps at step_size keep
        Exudyn's new one: reused there too, the accuracy test's ditch with spinning wheels came
        4.9 mm from the finer step, against 3.6 mm, for no measurable gain on the standard course."""
        step = solver.it.currentStepSize
        if self._jacobian_reusable and step == self._jacobian_step:
            self._jacobian_reusable = False
            solver.SetSystemJacobian(self._jacobian)
            return
        self._jacobian_reusable = False
        scale = solver.newmarkBeta * step * step
        velocity_factor = solver.newmarkGamma / (step * solver.newmarkBeta)
        solver.ComputeJacobianODE2RHS(mbs, -scale, -velocity_factor * scale, -scale, 0)
        # the mass matrix as Exudyn's own Jacobian takes it: the one of the last residual
        jacobian = solver.GetSystemJacobian() + (1.0 - solver.alphaM) / (1.0 - solver.alphaF) * solver.GetSystemMassMatrix()
        solver.SetSystemJacobian(jacobian)
        self._jacobian, self._jacobian_step = jacobian, step

    def _apply_commands(self) -> None:
        forces = [0.0] * m.N_LINKS
        for (link, sign), command in zip(DRIVES, self._commands):
            forces[link] = sign * command
        self._mbs.SetObjectParameter(self._model.tree, "jointForceVector", forces)

    def _coordinates(self) -> np.ndarray:
        return np.asarray(self._mbs.systemData.GetODE2Coordinates())

    def _delay_sensors(self, measured: dict[str, float]) -> dict[str, float]:
        """The outputs with every sensor reading as [sensors].latency ago; ground truth is now."""
        if not self._sensor_delay.active:
            return measured
        sensors = self._sensor_delay.delayed(self._steps_done, {name: measured[name] for name in SENSOR_NAMES})
        return {**measured, **sensors}

    def _measure(self) -> dict[str, float]:
        """Every output at the current state; noise and dropout drawn once per sample. Also
        what the body-contact gate needs for the next exchange step."""
        q_array = self._coordinates()
        q_t_array = np.asarray(self._mbs.systemData.GetODE2Coordinates_t())
        eps = 1e-6  # point velocities as a directional derivative of the kinematics
        q, q_t, q_ahead = q_array.tolist(), q_t_array.tolist(), (q_array + eps * q_t_array).tolist()
        axles, rotations = self._kinematics.frames(q)
        axles_ahead, rotations_ahead = self._kinematics.frames(q_ahead)
        s = self._sensors
        range_max = s["range_max"]

        emitters = [[axles[module][k] + mount * rotations[module][k][0] for k in range(3)]
                    for module, mount, _, _ in self._rangefinders]
        if self._surface is None:
            ranges = []
            for (module, _, beam_x, beam_z), emitter in zip(self._rangefinders, emitters):
                rotation = rotations[module]
                ranges.append(self._profile.ray_cast(
                    emitter[0], emitter[2],
                    rotation[0][0] * beam_x + rotation[0][2] * beam_z, rotation[2][0] * beam_x + rotation[2][2] * beam_z,
                    range_max))
            grounds = [self._profile.height_at(emitter[0]) for emitter in emitters]
        else:
            ranges = self._surface.ray_casts(
                emitters, [[rotations[module][k][0] * beam_x + rotations[module][k][2] * beam_z for k in range(3)]
                           for module, _, beam_x, beam_z in self._rangefinders], range_max)
            grounds = self._relief.height(np.array([e[0] for e in emitters]), np.array([e[1] for e in emitters])).tolist()
        # An emitter pressed into the terrain (a module's nose, 5 cm beyond its wheel's rim, pushed
        # against a wall) has its window on the surface: the shortest range, not the nothing that
        # a beam cast from inside the solid finds (range_max, read as an abyss).
        ranges = [0.0 if emitter[2] < ground else r for r, emitter, ground in zip(ranges, emitters, grounds)]
        if s["range_noise_std"] > 0:
            ranges = [r + noise for r, noise in zip(ranges, self._rng.normal(0.0, s["range_noise_std"], 3).tolist())]
        if s["range_dropout"] > 0:
            lost = (self._rng.random(3) < s["range_dropout"]).tolist()
            ranges = [range_max if dropped else r for r, dropped in zip(ranges, lost)]
        ranges = [0.0 if r < 0.0 else range_max if r > range_max else r for r in ranges]

        inclinations = [*pitch_roll(rotations[0]), *pitch_roll(rotations[2])]
        if s["inclinometer_noise_std"] > 0:
            noise = self._rng.normal(0.0, s["inclinometer_noise_std"], 4).tolist()
            inclinations = [angle + n for angle, n in zip(inclinations, noise)]
        joints = [-q[m.BEND], q[m.FRONT], -q[m.REAR]]
        if s["joint_noise_std"] > 0:
            joints = [joint + n for joint, n in zip(joints, self._rng.normal(0.0, s["joint_noise_std"], 3).tolist())]
        yaw_rate = body_yaw_rate(q, q_t) + s["gyro_bias"]
        if s["gyro_noise_std"] > 0:
            yaw_rate += float(self._gyro_rng.normal(0.0, s["gyro_noise_std"]))
        values = [*ranges, *inclinations, joints[0], -q_t[m.BEND], joints[1], joints[2],
                  q_t[m.FRONT], -q_t[m.REAR], *WHEEL_SPEEDS(q_t), yaw_rate]

        pitch, roll = pitch_roll(rotations[1])
        values += [q[0], q[1], q[2], pitch, roll, q[3], axles[0][0], axles[2][0]]
        if self._surface is not None:
            values += self._measure_on_surface(q, q_t, axles, rotations, axles_ahead, rotations_ahead, eps)
            assert len(values) == len(OUTPUT_NAMES)
            return {name: value + 0.0 for name, value in zip(OUTPUT_NAMES, values)}
        # normal forces with the contact law GeneralContact applies (stiffness in series,
        # damping in parallel), from each wheel's penetration and penetration rate
        wheels = self._kinematics.wheel_centres(axles, rotations)
        wheel_velocities = [((x_ahead - x) / eps, (z_ahead - z) / eps) for (x, z), (x_ahead, z_ahead)
                            in zip(wheels, self._kinematics.wheel_centres(axles_ahead, rotations_ahead))]
        self._wheel_loads = self._profile.normal_forces(wheels, wheel_velocities, self._vehicle["wheel_radius"],
                                                        self._model.contact_stiffness, self._model.contact_damping)
        values += self._wheel_loads
        self._update_holding(wheel_velocities, q_t)

        self._body_clearances, self._body_speed = self._body_clearances_and_speed(
            axles, rotations, axles_ahead, rotations_ahead, eps)
        self._quiet_factor = self._quiet_step_factor(q, q_t, wheels, wheel_velocities)

        assert len(values) == len(OUTPUT_NAMES)
        return {name: value + 0.0 for name, value in zip(OUTPUT_NAMES, values)}  # + 0.0: no -0.0
