"""suspension: design, simulate and compare active-suspension controllers on a 7-DoF full car."""

from .params import ActuatorParams, ArcParams, Config, ParameterError, VehicleParams, load_config
from .plant import CORNERS, FullCar
from .results import Results
from .road import parse_road, preset

__all__ = ["ActuatorParams", "ArcParams", "Config", "ParameterError", "VehicleParams", "load_config",
           "CORNERS", "FullCar", "Results", "parse_road", "preset", "simulate"]

from .outputs import version as _version  # noqa: E402  (pyproject.toml is the one source)

__version__ = _version()


def __getattr__(name: str):
    if name == "simulate":
        from .engine import simulate
        return simulate
    raise AttributeError(name)
