"""A generic FMI 2.0 co-simulation master driven by SSP 1.0 directories, in libcosim's nouns: an
execution built from an SSP, its slaves, an algorithm (Jacobi or Gauss-Seidel, fixed step),
observers (the CSV recorder, last values, the progress line) and a stop condition.

It knows nothing of vehicles: it imports fmpy and lxml, nothing of the project's other packages.
"""
from .algorithm import ALGORITHMS
from .errors import CosimError, FmuFault, InterfaceMismatchError, SspError
from .execution import Execution, simulate_ssp, time_grid
from .observers import CsvRecorder, LastValues, Observer, ProgressObserver
from .outdir import write_json
from .ssp import ComponentSpec, SystemStructure, read_ssp, write_ssp
from .trajectory import TrajectoryWriter, read_trajectory

__all__ = ["ALGORITHMS", "ComponentSpec", "CosimError", "CsvRecorder", "Execution", "FmuFault",
           "InterfaceMismatchError", "LastValues", "Observer", "ProgressObserver", "SspError", "SystemStructure",
           "TrajectoryWriter", "read_ssp", "read_trajectory", "simulate_ssp", "time_grid", "write_json",
           "write_ssp"]
