"""Writing SSP 1.0 directories: SystemStructure.ssd and resources/ (the FMUs, one .ssv parameter file
per component), readable by cosim.master, fmpy.ssp and libcosim alike.

Generic: components, signals and parameters come from the caller (for the project, the lists of
interface/signals.py).
"""
from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from lxml import etree

from .master import OSP_ANNOTATION, SSD_NAME

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
# libcosim reads the prefixes literally, so these exact ones are used, all declared on the root
# (an xmlns attribute on osp:Algorithm would read to libcosim as an unknown algorithm).
NSMAP = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS}
FMU_MIME_TYPE = "application/x-fmu-sharedlibrary"
# The name of every component's parameter set: one name for the whole system, as in Ecos's own SSP
# examples, because Ecos applies bindings only when the run names a set, and then only the sets of
# that name (EcosSimulation.init(parameter_set=PARAMETER_SET)); libcosim, FMPy and cosim.master
# apply every binding whatever its name.
PARAMETER_SET = "initialValues"
DEFAULT_STEP_SIZE = 0.01
SIGNAL_TYPES = ("Real", "Integer", "Boolean")


class SignalLike(Protocol):
    name: str
    type: str


@dataclass(frozen=True)
class ComponentSpec:
    """One FMU of the system: its inputs and outputs (objects with .name and .type, e.g.
    interface.signals.Signal) and the parameter values bound to it."""
    name: str
    fmu: Path
    inputs: Sequence[SignalLike] = ()
    outputs: Sequence[SignalLike] = ()
    parameters: Mapping[str, bool | int | float | str] = field(default_factory=dict)


def write_ssp(ssp_dir: str | Path, components: Sequence[ComponentSpec],
              connections: Sequence[tuple[str, str, str, str]] | None = None,
              step_size: float = DEFAULT_STEP_SIZE, stop_time: float | None = None, start_time: float = 0.0,
              name: str = "system") -> Path:
    """Write an SSP directory and return it. `connections` are (start component, output, end
    component, input); by default every input is fed by the one output of the same name of
    another component. The FMUs are copied to resources/<component>.fmu."""
    ssp_dir = Path(ssp_dir)
    names = [c.name for c in components]
    if len(set(names)) != len(names):
        raise ValueError(f"component names must be unique, got {names}")
    if connections is None:
        connections = connect_by_name(components)
    resources = ssp_dir / "resources"
    resources.mkdir(parents=True, exist_ok=True)

    root = _ssd("SystemStructureDescription", version="1.0", name=name)
    system = _ssd("System", root, name=name)
    elements = _ssd("Elements", system)
    for spec in components:
        fmu_name = f"{spec.name}.fmu"
        shutil.copyfile(spec.fmu, resources / fmu_name)
        component = _ssd("Component", elements, name=spec.name, type=FMU_MIME_TYPE,
                         source=f"resources/{fmu_name}")
        connectors = _ssd("Connectors", component)
        for kind, signals in (("input", spec.inputs), ("output", spec.outputs)):
            for signal in signals:
                if signal.type not in SIGNAL_TYPES:
                    raise ValueError(f"component {spec.name}, signal {signal.name}: type {signal.type!r} "
                                     f"(expected one of {', '.join(SIGNAL_TYPES)})")
                connector = _ssd("Connector", connectors, name=signal.name, kind=kind)
                _ssc(signal.type, connector)
        if spec.parameters:
            ssv = f"resources/{spec.name}.ssv"
            _write_parameter_set(ssp_dir / ssv, spec.parameters)
            bindings = _ssd("ParameterBindings", component)
            _ssd("ParameterBinding", bindings, source=ssv)
    if connections:
        wires = _ssd("Connections", system)
        for start_element, start_connector, end_element, end_connector in connections:
            _ssd("Connection", wires, startElement=start_element, startConnector=start_connector,
                 endElement=end_element, endConnector=end_connector)
    experiment = _ssd("DefaultExperiment", root, startTime=_number(start_time),
                      **({"stopTime": _number(stop_time)} if stop_time is not None else {}))
    annotation = _ssc("Annotation", _ssd("Annotations", experiment), type=OSP_ANNOTATION)
    algorithm = etree.SubElement(annotation, f"{{{OSP_NS}}}Algorithm")
    etree.SubElement(algorithm, f"{{{OSP_NS}}}FixedStepAlgorithm", baseStepSize=_number(step_size))
    etree.ElementTree(root).write(str(ssp_dir / SSD_NAME), pretty_print=True, xml_declaration=True,
                                  encoding="UTF-8")
    return ssp_dir


def connect_by_name(components: Sequence[ComponentSpec]) -> list[tuple[str, str, str, str]]:
    """Each input wired to the single output of the same name of another component, in the order
    of the components and their inputs. (For plant then controller, the first connection starts at
    the controller, so cosim.master's Gauss-Seidel steps the controller first, then the plant.)"""
    connections = []
    for target in components:
        for signal in target.inputs:
            sources = [c for c in components if c is not target and any(o.name == signal.name for o in c.outputs)]
            if len(sources) != 1:
                found = ", ".join(c.name for c in sources) or "none"
                raise ValueError(f"input {target.name}.{signal.name}: expected one component with an output "
                                 f"of that name, found {found}")
            connections.append((sources[0].name, signal.name, target.name, signal.name))
    return connections


def _write_parameter_set(path: Path, parameters: Mapping[str, Any]) -> None:
    root = etree.Element(f"{{{SSV_NS}}}ParameterSet", nsmap={"ssv": SSV_NS}, version="1.0", name=PARAMETER_SET)
    holder = etree.SubElement(root, f"{{{SSV_NS}}}Parameters")
    for key, value in parameters.items():
        parameter = etree.SubElement(holder, f"{{{SSV_NS}}}Parameter", name=key)
        type_name, text = _parameter_value(key, value)
        etree.SubElement(parameter, f"{{{SSV_NS}}}{type_name}", value=text)
    etree.ElementTree(root).write(str(path), pretty_print=True, xml_declaration=True, encoding="UTF-8")


def _parameter_value(key: str, value: Any) -> tuple[str, str]:
    if isinstance(value, bool):
        return "Boolean", "true" if value else "false"
    if isinstance(value, int):
        return "Integer", str(value)
    if isinstance(value, float):
        return "Real", _number(value)
    if isinstance(value, (str, Path)):
        return "String", str(value)
    raise ValueError(f"parameter {key}: cannot write a {type(value).__name__} ({value!r})")


def _number(value: float) -> str:
    return repr(float(value))


def _ssd(tag: str, parent=None, **attributes):
    return _element(SSD_NS, tag, parent, attributes)


def _ssc(tag: str, parent=None, **attributes):
    return _element(SSC_NS, tag, parent, attributes)


def _element(namespace: str, tag: str, parent, attributes):
    qualified = f"{{{namespace}}}{tag}"
    if parent is None:
        return etree.Element(qualified, attributes, nsmap=NSMAP)
    return etree.SubElement(parent, qualified, attributes)
