"""Exudyn for the plant, imported here once: by default its compiled module without range checks.

The exudyn wheel ships two builds of the same version: exudynCPP (range-checked, any CPU) and
exudynCPPfast (no range checks, AVX2 where the CPU has it). The fast one runs this model about
a third faster; only the rounding differs (the 160 s standard course, closed loop, agrees to
4e-11 m; tests/test_plant.py compares the two). The choice is made at the first import of
exudyn in a process and holds for the whole process: an EXUDYN_MODULE environment variable
(Exudyn's own switch, inherited by batch workers and FMU hosts) or an earlier `sys.exudynFast`
decides instead; EXUDYN_MODULE=regular keeps the checks.
"""
from __future__ import annotations

import contextlib
import io
import os
import sys

if "exudyn" not in sys.modules and not hasattr(sys, "exudynFast") and not os.environ.get("EXUDYN_MODULE"):
    sys.exudynFast = True
with contextlib.redirect_stdout(io.StringIO()):  # it announces the fast build on stdout
    import exudyn as exu
    import exudyn.itemInterface as eii

# "exudynCPPfast" or "exudynCPP": what this process runs (Exudyn has no public name for it)
BUILD = exu._compiledModuleName

__all__ = ["BUILD", "eii", "exu"]
