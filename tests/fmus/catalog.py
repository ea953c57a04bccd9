"""The small real FMUs the master's tests run on, built from the sources beside this file:
pythonfmu ones (integrator, faulty) and one in C (status) that returns any FMI status from a step."""
import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy

from fmu.build import DIGEST_SUFFIX, build_fmu, sources_digest

SOURCES = Path(__file__).resolve().parent
PYTHON_FMUS = ("integrator", "faulty")
C_FMU = SOURCES / "status"
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"


def build_test_fmus(out_dir: Path) -> dict[str, Path]:
    """{name: FMU path}; each rebuilt only when its sources changed."""
    out_dir = Path(out_dir)
    built = {name: build_fmu(SOURCES / f"{name}.py", out_dir / f"{name}.fmu") for name in PYTHON_FMUS}
    built["status"] = build_c_fmu(C_FMU, out_dir / "status.fmu")
    return built


def build_c_fmu(source_dir: Path, fmu_path: Path) -> Path:
    """Compile <source_dir>/*.c against fmpy's FMI 2.0 headers and zip it with its modelDescription.xml."""
    digest = sources_digest([source_dir])
    digest_file = fmu_path.with_name(fmu_path.name + DIGEST_SUFFIX)
    if fmu_path.is_file() and digest_file.is_file() and digest_file.read_text() == digest:
        return fmu_path
    identifier = fmpy.read_model_description(str(source_dir / "modelDescription.xml")).coSimulation.modelIdentifier
    fmu_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / f"{identifier}.so"
        subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-Wall", f"-I{FMI_HEADERS}", "-o", str(library),
                        *map(str, sorted(source_dir.glob("*.c")))], check=True)
        with zipfile.ZipFile(fmu_path, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(source_dir / "modelDescription.xml", "modelDescription.xml")
            zf.write(library, f"binaries/linux64/{identifier}.so")
            for source in sorted(source_dir.glob("*.c")):
                zf.write(source, f"sources/{source.name}")
    digest_file.write_text(digest)
    return fmu_path
