"""Building FMI 2.0 co-simulation FMUs with pythonfmu, fixed to validate cleanly, rebuilt only when
their sources change.

pythonfmu 0.7.0 writes a ModelStructure without InitialUnknowns, which FMI 2.0 requires for every
output (and calculated parameter) whose initial is "approx" or "calculated"; `build_fmu` adds them.
"""
from __future__ import annotations

import hashlib
import io
import os
import tempfile
import zipfile
from collections.abc import Iterable
from pathlib import Path
from xml.etree import ElementTree

import pythonfmu
from pythonfmu import FmuBuilder

from interface.config import REPO_ROOT
from interface.variants import VARIANTS

FMU_SOURCES = Path(__file__).resolve().parent
DEFAULT_OUT_DIR = FMU_SOURCES / "build"
# The digest of the sources an FMU was built from lives beside it, in <name>.fmu.sources.
DIGEST_SUFFIX = ".sources"

# Project packages and data bundled into the FMU resources, so that an FMU runs anywhere the pinned
# packages are installed. Every FMU carries all of them: FMUs in one process share the first copy
# of a package that any of them imported, and interface.config finds the data files (vehicles/,
# controllers/) beside that copy, whichever FMU it came from.
PROJECT_FILES = ("fmu/fmu_ports.py", "interface", "plant", "controller", "controllers", "vehicles")
# The FMUs, one per variant of interface/variants.py: name -> the slave script it is built from.
PROJECT_FMUS = {variant.fmu: variant.script for variant in VARIANTS}
# Slave scripts that build on another one, which must travel with them.
SCRIPT_IMPORTS = {"plant_fine_fmu.py": ("fmu/plant_fmu.py",), "baseline_fmu.py": ("fmu/controller_fmu.py",)}


class FmuBuildError(RuntimeError):
    """An FMU could not be built: names the script and what went wrong."""


def build_fmus(out_dir: str | Path = DEFAULT_OUT_DIR, names: Iterable[str] | None = None) -> dict[str, Path]:
    """Build (or reuse) the project's FMUs into `out_dir`: {name: path of name.fmu}."""
    out_dir = Path(out_dir)
    built = {}
    for name in names or PROJECT_FMUS:
        if name not in PROJECT_FMUS:
            raise FmuBuildError(f"unknown FMU {name!r} (known: {', '.join(PROJECT_FMUS)})")
        script = PROJECT_FMUS[name]
        built[name] = build_fmu(FMU_SOURCES / script, out_dir / f"{name}.fmu",
                                [REPO_ROOT / p for p in PROJECT_FILES + SCRIPT_IMPORTS.get(script, ())])
    return built


def build_fmu(script: str | Path, fmu_path: str | Path, project_files: Iterable[str | Path] = (),
              reuse: bool = True) -> Path:
    """Build the pythonfmu `script` (with `project_files`: files or package folders) into
    `fmu_path`, unless an FMU built from identical sources is already there."""
    script, fmu_path = Path(script), Path(fmu_path)
    project_files = [Path(p) for p in project_files]
    for path in [script, *project_files]:
        if not path.exists():
            raise FmuBuildError(f"{script.name}: source {path} does not exist")
    digest = sources_digest([script, *project_files])
    digest_file = fmu_path.with_name(fmu_path.name + DIGEST_SUFFIX)
    if reuse and fmu_path.is_file() and digest_file.is_file() and digest_file.read_text() == digest:
        return fmu_path
    fmu_path.parent.mkdir(parents=True, exist_ok=True)
    # Build beside the target and rename, so that a concurrent reader never sees half an FMU.
    with tempfile.TemporaryDirectory(dir=fmu_path.parent, prefix=".build-") as tmp:
        staged = Path(tmp) / fmu_path.name
        try:
            FmuBuilder.build_FMU(script, dest=staged, project_files=project_files)
        except Exception as error:  # pythonfmu reports import and class errors in many forms
            raise FmuBuildError(f"{script.name}: pythonfmu could not build it: {error}") from error
        add_initial_unknowns(staged)
        os.replace(staged, fmu_path)
    digest_file.write_text(digest)
    return fmu_path


def sources_digest(paths: Iterable[Path]) -> str:
    """SHA-256 over the names and contents of every source file under `paths`, and pythonfmu's version."""
    sha = hashlib.sha256(pythonfmu.__version__.encode())
    for root in paths:
        files = [root] if root.is_file() else sorted(
            f for f in root.rglob("*") if f.is_file() and "__pycache__" not in f.parts)
        for f in files:
            sha.update(str(f.relative_to(root.parent)).encode() + b"\0" + f.read_bytes())
    return sha.hexdigest()


def add_initial_unknowns(fmu_path: Path) -> None:
    """Rewrite the FMU's modelDescription.xml with the ModelStructure/InitialUnknowns FMI 2.0 asks for:
    every output and calculated parameter whose initial is "approx" or "calculated" (the default)."""
    with zipfile.ZipFile(fmu_path) as zf:
        entries = {info: zf.read(info) for info in zf.infolist()}
    description_info = next(i for i in entries if i.filename == "modelDescription.xml")
    root = ElementTree.fromstring(entries[description_info])
    variables = root.find("ModelVariables").findall("ScalarVariable")
    unknowns = [index for index, v in enumerate(variables, 1)
                if v.get("causality") in ("output", "calculatedParameter")
                and v.get("initial", "calculated") in ("approx", "calculated")]
    structure = root.find("ModelStructure")
    for old in structure.findall("InitialUnknowns"):
        structure.remove(old)
    if unknowns:
        # Schema order: Outputs, Derivatives, InitialUnknowns.
        initial = ElementTree.SubElement(structure, "InitialUnknowns")
        for index in unknowns:
            ElementTree.SubElement(initial, "Unknown", index=str(index))
    ElementTree.indent(root)
    entries[description_info] = ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        for info, data in entries.items():
            zf.writestr(info.filename, data)
    fmu_path.write_bytes(buffer.getvalue())
