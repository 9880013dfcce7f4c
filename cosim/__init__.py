"""Co-simulation of the sprayboom FMUs on fmpy: components, the master, SSP systems."""

from cosim.component import Component, FMUError, RealPort

__all__ = ["Component", "FMUError", "RealPort"]
