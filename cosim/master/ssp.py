"""SSP 1.0 directories: reading one (SystemStructure.ssd with its .ssv parameter files and
resources/, validated by fmpy.ssp.ssd against the SSP schemas) and writing one that this master,
fmpy.ssp, libcosim and Ecos all read.

Generic: components, signals and parameters come from the caller.
"""
from __future__ import annotations

import io
import shutil
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from fmpy.ssp import ssd as fmpy_ssd
from lxml import etree

from .errors import SspError

SSD_NAME = "SystemStructure.ssd"
OSP_ANNOTATION = "com.opensimulationplatform"
SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
# libcosim reads the prefixes literally, so these exact ones are used, all declared on the root
# (an xmlns attribute on osp:Algorithm would read to libcosim as an unknown algorithm).
NSMAP = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS}
FMU_MIME_TYPE = "application/x-fmu-sharedlibrary"
DEFAULT_STEP_SIZE = 0.01
SIGNAL_TYPES = ("Real", "Integer", "Boolean")


# ---------------------------------------------------------------------------------------------
# Reading

@dataclass(frozen=True)
class Connector:
    name: str
    kind: str  # input, output, parameter, calculatedParameter, inout


@dataclass(frozen=True)
class Component:
    name: str
    source: Path                                       # the FMU file
    connectors: tuple[Connector, ...] = ()
    parameters: Mapping[str, tuple[str, str]] = field(default_factory=dict)  # name -> (type, value text)


@dataclass(frozen=True)
class Connection:
    start_component: str
    start_connector: str
    end_component: str
    end_connector: str

    def __str__(self) -> str:
        return f"{self.start_component}.{self.start_connector} -> {self.end_component}.{self.end_connector}"


@dataclass(frozen=True)
class SystemStructure:
    ssd: Path
    name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None


def read_ssp(ssp_dir: str | Path) -> SystemStructure:
    """The system structure of an SSP directory (SystemStructure.ssd, its .ssv files, resources/),
    validated against the SSP 1.0 schemas by fmpy.ssp.ssd."""
    ssp_dir = Path(ssp_dir)
    ssd_path = ssp_dir / SSD_NAME
    if not ssd_path.is_file():
        raise SspError(f"{ssp_dir}: not an SSP directory (no {SSD_NAME})")
    # fmpy reads SSPs as zip archives: give it one in memory holding the XML files of the directory.
    archive = io.BytesIO()
    with zipfile.ZipFile(archive, "w") as zf:
        for path in ssp_dir.rglob("*"):
            if path.is_file() and path.suffix in (".ssd", ".ssv", ".ssm", ".ssb"):
                zf.write(path, path.relative_to(ssp_dir).as_posix())
    try:
        description = fmpy_ssd.read_ssd(archive, validate=True)
        root = etree.parse(str(ssd_path)).getroot()
    except etree.XMLSyntaxError as error:
        raise SspError(f"{ssd_path}: not well-formed XML: {error}") from None
    except KeyError as error:  # a ParameterBinding source that is not in the directory
        raise SspError(f"{ssd_path}: a referenced file is missing: {error}") from None
    except Exception as error:  # fmpy raises a bare Exception when the schema validation fails
        raise SspError(f"{ssd_path}: {error}") from None

    system = description.system
    components = []
    for element in system.elements:
        if not isinstance(element, fmpy_ssd.Component):
            raise SspError(f"{ssd_path}: element '{element.name}': only FMU components are supported "
                           "(no nested systems or signal dictionaries)")
        if not element.source:
            raise SspError(f"{ssd_path}: component '{element.name}' has no source")
        parameters: dict[str, tuple[str, str]] = {}
        for binding in element.parameterBindings:
            prefix = binding.prefix or ""
            for parameter_set in binding.parameterValues:
                for parameter in parameter_set.parameters:
                    name = parameter.name[len(prefix):] if parameter.name.startswith(prefix) else parameter.name
                    parameters[name] = (parameter.type, parameter.value)
        components.append(Component(
            name=element.name, source=(ssp_dir / element.source).resolve(),
            connectors=tuple(Connector(c.name, c.kind) for c in element.connectors), parameters=parameters))
    connections = []
    for c in system.connections:
        if c.startElement is None or c.endElement is None:
            raise SspError(f"{ssd_path}: connection {c.startConnector} -> {c.endConnector}: connections to "
                           "the system's own connectors are not supported")
        if getattr(c, "linearTransformation", None) is not None:
            raise SspError(f"{ssd_path}: connection {c.startElement}.{c.startConnector} -> "
                           f"{c.endElement}.{c.endConnector}: transformations are not supported")
        connections.append(Connection(c.startElement, c.startConnector, c.endElement, c.endConnector))
    start_time, stop_time, step_size = _default_experiment(root)
    return SystemStructure(ssd=ssd_path, name=system.name or ssp_dir.name, components=tuple(components),
                           connections=tuple(connections), start_time=start_time, stop_time=stop_time,
                           step_size=step_size)


def _default_experiment(root: etree._Element) -> tuple[float, float | None, float | None]:
    """startTime, stopTime and the fixed step: libcosim's OSP annotation
    (osp:FixedStepAlgorithm baseStepSize), else SSP's SimulationInformation/FixedStepMaster."""
    ns = fmpy_ssd.ns
    experiment = root.find("ssd:DefaultExperiment", ns)
    start, stop, step = 0.0, None, None
    if experiment is not None:
        start = float(experiment.get("startTime", 0.0))
        stop = float(experiment.get("stopTime")) if experiment.get("stopTime") is not None else None
        for annotation in experiment.findall("ssd:Annotations/ssc:Annotation", ns):
            if annotation.get("type") == OSP_ANNOTATION:
                for algorithm in annotation.iter("{*}FixedStepAlgorithm"):
                    step = float(algorithm.get("baseStepSize"))
    if step is None:
        master = root.find("ssd:System/ssd:SimulationInformation/ssd:FixedStepMaster", ns)
        if master is not None and master.get("stepSize") is not None:
            step = float(master.get("stepSize"))
    return start, stop, step


# ---------------------------------------------------------------------------------------------
# Writing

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
            _write_parameter_set(ssp_dir / ssv, spec.name, spec.parameters)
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


def _write_parameter_set(path: Path, name: str, parameters: Mapping[str, Any]) -> None:
    root = etree.Element(f"{{{SSV_NS}}}ParameterSet", nsmap={"ssv": SSV_NS}, version="1.0", name=name)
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
