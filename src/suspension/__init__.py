"""suspension: design, simulate and compare active-suspension controllers on a 7-DoF full car.

The names below are imported on first use (PEP 562), so ``import suspension`` and the command
line's start-up (``suspension --version``) do not pay for numpy, scipy or numba.
"""

__all__ = ["ActuatorParams", "ArcParams", "Config", "ParameterError", "VehicleParams", "load_config",
           "CORNERS", "FullCar", "Results", "parse_road", "preset", "simulate"]

# name -> the module that defines it
_LAZY = {"ParameterError": "suspension.exceptions",
         **dict.fromkeys(("CORNERS", "ActuatorParams", "ArcParams", "Config", "VehicleParams", "load_config"),
                         "suspension.model.params"),
         "FullCar": "suspension.model.plant", "parse_road": "suspension.model.road", "preset": "suspension.model.road",
         "Results": "suspension.simulation.results", "simulate": "suspension.simulation.engine"}


def __getattr__(name: str):
    if name == "__version__":  # pyproject.toml is the one source
        from suspension.outputs import version

        return version()
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'suspension' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*__all__, "__version__"])
