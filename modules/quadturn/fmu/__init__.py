"""FMI 2.0 Co-Simulation FMUs from CasADi step functions: code generation, modelDescription.xml, build, checks."""

from quadturn.fmu.build import build_fmu

__all__ = ["build_fmu"]
