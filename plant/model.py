"""The vehicle as an Exudyn kinematic tree with GeneralContact against the terrain.

Links (one coordinate each, index = link):
  0-5   floating base: x, y, z, yaw (Z), pitch (Y), roll (X); link 5 is the middle module
  6     bend revolute (Y) at the middle axle, a massless arm
  7     front module, prismatic along the bent arm, axle at axle_spacing + q
  8     rear module, prismatic along the middle module, axle at -(axle_spacing - q): q <= 0
  9-14  wheels 1..6 (front left, front right, middle left, middle right, rear left, rear right)
Exudyn's positive rotation about +y lowers the nose, so the bend angle is -q6; the rear
extension is -q8.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from interface.vehicle import vehicle_mass, wheel_spin_inertia

from .exudyn_build import eii, exu
from .terrain import HALF_WIDTH, Profile, contact_mesh

MIDDLE, BEND, FRONT, REAR = 5, 6, 7, 8
WHEELS = (9, 10, 11, 12, 13, 14)
WHEEL_PARENTS = (FRONT, FRONT, MIDDLE, MIDDLE, REAR, REAR)
MODULES = (FRONT, MIDDLE, REAR)
N_LINKS = 15
# Drives in the order of interface.signals.COMMANDS: six wheels, front and rear extension,
# bend; the sign turns the signal convention into the joint coordinate's.
DRIVE_LINKS = WHEELS + (FRONT, REAR, BEND)
DRIVE_SIGNS = np.array([1.0] * 6 + [1.0, -1.0, -1.0])
# Body contact spheres per module, on its axis, from end to end: 5 leave dips of 23 mm between
# them under the body (a corner can poke that far in); each sphere costs a tree-marker update
# with its Jacobian (about 6 us) per right-hand side and per contact search.
BODY_SPHERES = 5


@dataclass
class Model:
    mbs: exu.MainSystem
    tree: exu.ObjectIndex
    contacts: tuple                    # GeneralContact of the wheels, then two of the bodies
    wheel_spheres: list[int]           # local indices in the wheel contact, wheel order
    contact_stiffness: float           # effective (sphere and triangle in series)
    contact_damping: float             # effective (parallel)
    drive_limits: np.ndarray           # saturation of each drive, order of DRIVE_LINKS
    body_spheres: np.ndarray           # positions along each module's axis from its axle
    body_radius: float
    body_markers: list                 # tree markers of the body spheres, module by module
    terrain: dict                      # what fills a contact set: ground marker, mesh, friction, ...


def _box_inertia(mass: float, lx: float, ly: float, lz: float) -> np.ndarray:
    return mass / 12.0 * np.diag([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2])


def _wheel_inertia(vehicle: dict) -> np.ndarray:
    mass, radius, width = vehicle["wheel_mass"], vehicle["wheel_radius"], vehicle["wheel_width"]
    across = mass * (3 * radius**2 + width**2) / 12.0
    return np.diag([across, wheel_spin_inertia(vehicle), across])


def settled_sinkage(vehicle: dict, stiffness: float, gravity: float) -> float:
    """Static wheel sinkage with the weight shared equally by the six wheels (the modules
    and wheels are symmetric about the middle axle at nominal configuration)."""
    return vehicle_mass(vehicle) * gravity / 6.0 / stiffness


def initial_pose(terrain: Profile, vehicle: dict, sinkage: float,
                 cross_slope: float = 0.0) -> tuple[float, float, float, float]:
    """Middle axle x, z and the pitch and roll coordinates of the vehicle at rest, rear axle
    above x = 0, middle axle above y = 0, on the straight line through the ground under the
    rear and the front axle (level ground for every scenario; the slope tests use an inclined
    plane), tilted across by the cross slope (tan A; the start is then level along x)."""
    spacing = vehicle["axle_spacing"]
    rise = terrain.height_at(2 * spacing) - terrain.height_at(0.0)
    slope = math.atan2(rise, 2 * spacing)
    roll = math.atan(cross_slope)
    tilt = math.cos(slope) * math.cos(roll)  # exactly cos(slope) without a cross slope
    clearance = (vehicle["wheel_radius"] - sinkage * tilt) / tilt
    x = spacing * math.cos(slope)
    z = terrain.height_at(0.0) + clearance + spacing * math.sin(slope)
    # a positive rotation about +y lowers the nose, one about +x raises the left side
    return x, z, -slope, roll


def build(mbs: exu.MainSystem, params: dict, profile: np.ndarray, friction: float,
          mesh: tuple[np.ndarray, np.ndarray] | None = None, cross_slope: float = 0.0) -> Model:
    """The vehicle on the extruded profile, or on the triangle mesh of a 3D terrain (points,
    triangles; plant/surface.py) whose start is tilted across by cross_slope (tan A)."""
    v, s = params["vehicle"], params["solver"]
    r, spacing, track = v["wheel_radius"], v["axle_spacing"], v["track"]
    g = s["gravity"]
    k_eff = s["contact_stiffness"] / 2.0
    d_eff = 2.0 * s["contact_damping"]

    module_inertia = _box_inertia(v["module_mass"], v["module_length"], v["module_width"], v["module_height"])
    wheel_inertia = _wheel_inertia(v)
    zero = np.zeros((3, 3))
    jt = exu.JointType
    joint_types = [jt.PrismaticX, jt.PrismaticY, jt.PrismaticZ, jt.RevoluteZ, jt.RevoluteY, jt.RevoluteX,
                   jt.RevoluteY, jt.PrismaticX, jt.PrismaticX] + [jt.RevoluteY] * 6
    parents = [-1, 0, 1, 2, 3, 4, MIDDLE, BEND, MIDDLE, *WHEEL_PARENTS]
    offsets = [[0, 0, 0]] * 6 + [[0, 0, 0], [spacing, 0, 0], [-spacing, 0, 0]]
    for side in (1, -1) * 3:  # left (+y) then right, per axle
        offsets.append([0, side * track / 2, 0])
    masses = [0.0] * 5 + [v["module_mass"], 0.0, v["module_mass"], v["module_mass"]] + [v["wheel_mass"]] * 6
    inertias = [zero] * 5 + [module_inertia, zero, module_inertia, module_inertia] + [wheel_inertia] * 6

    q0 = np.zeros(N_LINKS)
    q0[0], q0[2], q0[4], q0[5] = initial_pose(Profile(profile), v, settled_sinkage(v, k_eff, g), cross_slope)

    node = mbs.AddNode(eii.NodeGenericODE2(referenceCoordinates=[0.0] * N_LINKS, initialCoordinates=q0.tolist(),
                                           initialCoordinates_t=[0.0] * N_LINKS, numberOfODE2Coordinates=N_LINKS))
    damping = np.zeros(N_LINKS)
    damping[list(WHEELS)] = v["wheel_damping"]
    damping[[FRONT, REAR]] = v["extension_damping"]
    damping[BEND] = v["bend_damping"]
    tree = mbs.AddObject(eii.ObjectKinematicTree(
        nodeNumber=node, gravity=[0, 0, -g], baseOffset=[0, 0, 0], jointTypes=joint_types, linkParents=parents,
        jointTransformations=exu.Matrix3DList([np.eye(3)] * N_LINKS), jointOffsets=exu.Vector3DList(offsets),
        linkInertiasCOM=exu.Matrix3DList(inertias), linkCOMs=exu.Vector3DList([[0, 0, 0]] * N_LINKS), linkMasses=masses, jointForceVector=[0.0] * N_LINKS,
        jointPositionOffsetVector=[0.0] * N_LINKS, jointVelocityOffsetVector=[0.0] * N_LINKS,
        jointPControlVector=[0.0] * N_LINKS, jointDControlVector=damping.tolist()))

    _add_joint_stops(mbs, node, v)

    ground_marker = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=mbs.AddObject(eii.ObjectGround()),
                                                      localPosition=[0, 0, 0]))
    # Contact sets against the same terrain, all with sphere-sphere contact on: with it off,
    # Exudyn also skips the sphere-triangle Jacobian and Newton stalls. So no two spheres of a
    # set may overlap: the wheels never do (axles stay >= axle_spacing apart, body spheres lie
    # track/2 to the side), but neighbouring body spheres along a module do, so they alternate
    # between two body sets (spheres of different modules stay >= 0.2 m apart).
    if mesh is None:
        points, triangles = contact_mesh(profile)
        box = _search_box(np.asarray(points), r + spacing, cells_y=1)
    else:
        points, triangles = mesh[0].tolist(), mesh[1].tolist()
        box = _search_box(mesh[0], r + spacing, cells_y=int(np.clip(2 * HALF_WIDTH / 0.4, 1, 100)))
    terrain = {"ground_marker": ground_marker, "points": points, "triangles": triangles, "friction": friction,
               "solver": s, "search_box": box}
    wheel_contact = mbs.AddGeneralContact()
    _fill_terrain_contact(wheel_contact, **terrain)
    wheel_spheres = []
    for link in WHEELS:
        marker = mbs.AddMarker(eii.MarkerKinematicTreeRigid(objectNumber=tree, linkNumber=link,
                                                            localPosition=[0, 0, 0]))
        wheel_spheres.append(wheel_contact.AddSphereWithMarker(marker, r, s["contact_stiffness"],
                                                               s["contact_damping"], 0))
    body_contacts = (mbs.AddGeneralContact(), mbs.AddGeneralContact())
    body_radius = v["module_height"] / 2.0
    reach = v["module_length"] / 2.0 - body_radius
    body_spheres = np.linspace(-reach, reach, BODY_SPHERES)
    body_markers = [mbs.AddMarker(eii.MarkerKinematicTreeRigid(objectNumber=tree, linkNumber=link,
                                                               localPosition=[float(x), 0, 0]))
                    for link in MODULES for x in body_spheres]
    for contact in body_contacts:
        _empty_contact(contact, terrain)

    limits = np.array([v["wheel_torque_max"]] * 6 + [v["extension_force_max"]] * 2 + [v["bend_torque_max"]])
    return Model(mbs=mbs, tree=tree, contacts=(wheel_contact, *body_contacts), wheel_spheres=wheel_spheres, contact_stiffness=k_eff,
                 contact_damping=d_eff, drive_limits=limits, body_spheres=body_spheres, body_radius=body_radius,
                 body_markers=body_markers, terrain=terrain)


def set_body_contact(model: Model, spheres: tuple[bool, ...]) -> None:
    """Fill the two body contact sets with the terrain and the body spheres flagged (order of
    body_markers: module by module, along each), or empty them when none is. Exudyn's contact
    search after every Newton iteration visits each sphere of a set even while the set is
    switched off (isActive), and each sphere costs a pass over the whole kinematic tree per
    right-hand side: idle body contact is an empty set, and a sphere far from the terrain is
    left out. The caller assembles the system again."""
    contacts = model.contacts[1:]
    for contact in contacts:
        _empty_contact(contact, model.terrain)
    if not any(spheres):
        return
    for contact in contacts:
        _fill_terrain_contact(contact, **model.terrain)
    solver = model.terrain["solver"]
    for index, (marker, wanted) in enumerate(zip(model.body_markers, spheres)):
        if wanted:  # neighbours along a module alternate between the sets
            contacts[index % BODY_SPHERES % 2].AddSphereWithMarker(marker, model.body_radius,
                                                                   solver["contact_stiffness"],
                                                                   solver["contact_damping"], 0)


def _empty_contact(contact: exu.GeneralContact, terrain: dict) -> None:
    contact.Reset(freeMemory=False)  # with the memory freed, filling it again crashes Assemble
    # Assemble wants a friction pairing and a search box even for a set without items
    contact.SetFrictionPairings(np.array([[terrain["friction"]]]))
    _size_search_tree(contact, terrain["search_box"])


def _fill_terrain_contact(contact: exu.GeneralContact, ground_marker: exu.MarkerIndex, points: list,
                          triangles: list, friction: float, solver: dict, search_box: tuple) -> None:
    contact.SetFrictionPairings(np.array([[friction]]))
    contact.frictionProportionalZone = solver["friction_proportional_zone"]
    contact.sphereSphereContact = True
    # a wheel on a step corner touches the edge of two triangles at one point: count it once
    contact.excludeDuplicatedTrigSphereContactPoints = True
    # contact damping never pulls a wheel back onto the terrain (Exudyn's explicit solvers
    # ignore this for sphere-triangle contacts: there the damping does pull)
    contact.keepContactWhilePenetrating = False
    contact.AddTrianglesRigidBodyBased(rigidBodyMarkerIndex=ground_marker, contactStiffness=solver["contact_stiffness"],
                                       contactDamping=solver["contact_damping"], frictionMaterialIndex=0,
                                       pointList=points, triangleList=triangles, staticTriangles=True)
    _size_search_tree(contact, search_box)


def _search_box(points: np.ndarray, reach_up: float, cells_y: int) -> tuple[list, list, list]:
    """A search box around the terrain's points and anything the vehicle can reach above
    them, and its cells: about 0.4 m along x (and across, cells_y)."""
    xs, zs = points[:, 0], points[:, 2]
    margin = 1.0
    cells_x = int(np.clip((xs.max() - xs.min()) / 0.4, 4, 400))
    return ([xs.min() - margin, -HALF_WIDTH - margin, zs.min() - margin],
            [xs.max() + margin, HALF_WIDTH + margin, zs.max() + reach_up + margin], [cells_x, cells_y, 4])


def _size_search_tree(contact: exu.GeneralContact, search_box: tuple) -> None:
    low, high, cells = search_box
    contact.SetSearchTreeBox(low, high)
    contact.SetSearchTreeCellSize(cells)


def joint_stops(v: dict) -> list[tuple[int, float, float, float, float]]:
    """The stops of the two prismatic joints and the bend: link, lower and upper limit of the
    joint coordinate, stiffness, damping."""
    bend_min, bend_max = math.radians(v["bend_min_deg"]), math.radians(v["bend_max_deg"])
    return [
        (FRONT, 0.0, v["extension_max"], v["stop_stiffness_linear"], v["stop_damping_linear"]),
        (REAR, -v["extension_max"], 0.0, v["stop_stiffness_linear"], v["stop_damping_linear"]),
        (BEND, -bend_max, -bend_min, v["stop_stiffness_angular"], v["stop_damping_angular"]),
    ]


def _add_joint_stops(mbs: exu.MainSystem, node: exu.NodeIndex, v: dict) -> None:
    """Penalty spring-damper stops at both ends of the two prismatic joints and the bend."""
    ground_coordinate = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=mbs.AddNode(eii.NodePointGround()),
                                                               coordinate=0))
    for link, lower, upper, stiffness, damping in joint_stops(v):
        joint = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=link))
        state = mbs.AddNode(eii.NodeGenericData(initialCoordinates=[0.0, 0.0, 0.0], numberOfDataCoordinates=3))
        mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamperExt(
            markerNumbers=[ground_coordinate, joint], nodeNumber=state, useLimitStops=True,
            limitStopsLower=lower, limitStopsUpper=upper, limitStopsStiffness=stiffness,
            limitStopsDamping=damping, frictionProportionalZone=1e-3))
