"""How the slaves step through one macro step (libcosim's algorithm): the connections as routes
between exchange buffers, and the two fixed-step orders.

- Jacobi: every slave steps from the outputs all slaves had at the start of the macro step (as
  libcosim's fixed-step algorithm does);
- Gauss-Seidel: the slaves step one after another, each on the latest outputs; the order is that
  in which components first appear as the source of a connection, then the rest in SSD order.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .slave import Slave
from .ssp import SystemStructure



@dataclass
class Route:
    """One connection as buffer positions: source values[i] -> target values[j]."""
    source: Any
    source_index: int
    target: Any
    target_index: int
    target_owner: str


def connect(system: SystemStructure, slaves: Mapping[str, Slave]) -> list[Route]:
    """Prepare every slave's exchange buffers and return the system's connections as routes."""
    inputs: dict[str, list[str]] = {name: [] for name in slaves}
    for c in system.connections:
        inputs[c.end_component].append(c.end_connector)
    for name, slave in slaves.items():
        slave.prepare_exchange(inputs[name])
    routes = []
    for c in system.connections:
        source, target = slaves[c.start_component], slaves[c.end_component]
        type_name = source.variables[c.start_connector].type
        source_names, _, source_values, _ = source.out[type_name]
        target_names, _, target_values, _ = target.inp[type_name]
        routes.append(Route(source_values, source_names.index(c.start_connector),
                            target_values, target_names.index(c.end_connector), c.end_component))
    return routes


class Jacobi:
    """Every slave steps on the outputs all of them had at the step's start."""

    name = "jacobi"

    def __init__(self, system: SystemStructure, slaves: Mapping[str, Slave], routes: Sequence[Route]):
        self.slaves, self.routes = list(slaves.values()), list(routes)

    def step(self, sim_time: float, step_size: float, next_time: float) -> None:
        for route in self.routes:
            route.target[route.target_index] = route.source[route.source_index]
        for slave in self.slaves:
            slave.write_inputs(sim_time)
        for slave in self.slaves:
            slave.step(sim_time, step_size)
        for slave in self.slaves:
            slave.read_outputs(next_time)


class GaussSeidel:
    """The slaves step one after another, each on the latest outputs of those before it."""

    name = "gauss-seidel"

    def __init__(self, system: SystemStructure, slaves: Mapping[str, Slave], routes: Sequence[Route]):
        self.sequence = [(slaves[name], [r for r in routes if r.target_owner == name])
                         for name in stepping_order(system)]

    def step(self, sim_time: float, step_size: float, next_time: float) -> None:
        for slave, routes_in in self.sequence:
            for route in routes_in:
                route.target[route.target_index] = route.source[route.source_index]
            slave.write_inputs(sim_time)
            slave.step(sim_time, step_size)
            slave.read_outputs(next_time)


def stepping_order(system: SystemStructure) -> list[str]:
    """Gauss-Seidel's order: components as they first appear as the source of a connection, then
    the rest in SSD order."""
    order = []
    for c in system.connections:
        if c.start_component not in order:
            order.append(c.start_component)
    return order + [c.name for c in system.components if c.name not in order]


ALGORITHM_CLASSES = {algorithm.name: algorithm for algorithm in (Jacobi, GaussSeidel)}
ALGORITHMS = tuple(ALGORITHM_CLASSES)
