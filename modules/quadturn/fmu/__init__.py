"""FMI 2.0 Co-Simulation FMUs from CasADi step functions: code generation, modelDescription.xml, build, checks.

``build_fmu`` is imported on first use (it brings CasADi), so that importing a light part of this package (the
``quadturn fmu`` command's parser) stays light.
"""

__all__ = ["build_fmu"]


def __getattr__(name: str):
    if name == "build_fmu":
        from quadturn.fmu.build import build_fmu

        return build_fmu
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
