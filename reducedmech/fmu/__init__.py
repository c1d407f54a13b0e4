"""FMI 2.0 and 3.0 FMUs (Model Exchange, and Co-Simulation by a fixed-step RK4 inside)
from the generated C of a mechanism (docs/fmu.md)."""

from .build import FMUError, build_fmu, fmu_file_name, fmu_files

__all__ = ["FMUError", "build_fmu", "fmu_file_name", "fmu_files"]
