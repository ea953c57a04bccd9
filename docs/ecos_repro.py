"""Minimal reproduction: Ecos (ecospy 0.7.2) ignores the status an FMU returns and calls on after
fmi2Fatal, and pythonfmu 0.7.0 FMUs answer the next call with a crash (see docs/ecos.md).

Two systems of the test FMUs (tests/fmus/), each run by Ecos in a subprocess:
1. "status", an FMU in C whose fmi2DoStep returns fmi2Fatal from t = 0.5 on: Ecos steps on to
   t = 1.0 and reports nothing (FMI 2.0: after fmi2Fatal no function but fmi2FreeInstance may be
   called; our master stops there with outcome "error").
2. "faulty", a pythonfmu FMU whose do_step raises from t = 0.5 on (pythonfmu reports fmi2Fatal and
   releases its Python objects at once, leaving its pointers to them dangling): Ecos's next call
   into it reads freed memory and the process dies with SIGSEGV.

    .venv/bin/python docs/ecos_repro.py
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]

from cosim.master.ssp import ComponentSpec, write_ssp  # noqa: E402
from fmus.catalog import build_test_fmus  # noqa: E402

STEP, STOP, FAIL_AT = 0.1, 1.0, 0.5
RUN_ECOS = """
import sys
from ecos_peer import ecos_simulation
simulation = ecos_simulation(sys.argv[1])
for _ in range(int(sys.argv[2])):
    simulation.step(1)
    print(f"t = {simulation.get_time():.1f}: y = {simulation.get_real('bad::y')}", flush=True)
simulation.terminate()
simulation.free()
print("Ecos reported no error")
"""


def system(fmu: Path, ssp_dir: Path, parameters: dict) -> Path:
    """The failing FMU alone, its output fed back to its input."""
    def signal(name):
        return SimpleNamespace(name=name, type="Real")
    return write_ssp(ssp_dir, [ComponentSpec("bad", fmu, [signal("u")], [signal("y")], parameters)],
                     connections=[("bad", "y", "bad", "u")], step_size=STEP, stop_time=STOP)


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="ecos-repro-") as tmp:
        tmp = Path(tmp)
        fmus = build_test_fmus(tmp / "fmus")
        cases = {"status (C): fmi2DoStep returns fmi2Fatal": system(fmus["status"], tmp / "status",
                                                                     {"fail_at": FAIL_AT, "status": 4}),
                 "faulty (pythonfmu): do_step raises": system(fmus["faulty"], tmp / "faulty",
                                                              {"failure": "raise", "fail_at": FAIL_AT})}
        for title, ssp in cases.items():
            result = subprocess.run([sys.executable, "-c", RUN_ECOS, str(ssp), str(round(STOP / STEP))],
                                    capture_output=True, text=True, cwd=REPO / "tests", env={**os.environ, "TMPDIR": str(tmp)})
            print(f"== {title} from t = {FAIL_AT}, Ecos run to t = {STOP}")
            print(result.stdout.rstrip())
            print(f"exit code {result.returncode}" + (" (SIGSEGV)" if result.returncode == -11 else ""))


if __name__ == "__main__":
    main()
