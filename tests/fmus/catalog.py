"""The small real FMUs the master's tests run on, built from the sources beside this file."""
from pathlib import Path

from fmu.build import build_fmu

SOURCES = Path(__file__).resolve().parent
TEST_FMUS = ("integrator", "faulty")


def build_test_fmus(out_dir: Path) -> dict[str, Path]:
    """{name: FMU path}; rebuilt only when a source changed."""
    return {name: build_fmu(SOURCES / f"{name}.py", Path(out_dir) / f"{name}.fmu") for name in TEST_FMUS}
