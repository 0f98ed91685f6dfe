"""suspension: design, simulate and compare active-suspension controllers on a 7-DoF full car."""

from suspension.exceptions import ParameterError
from suspension.model.params import CORNERS, ActuatorParams, ArcParams, Config, VehicleParams, load_config
from suspension.model.plant import FullCar
from suspension.model.road import parse_road, preset
from suspension.simulation.results import Results

__all__ = ["ActuatorParams", "ArcParams", "Config", "ParameterError", "VehicleParams", "load_config",
           "CORNERS", "FullCar", "Results", "parse_road", "preset", "simulate"]

from suspension.outputs import version as _version  # noqa: E402  (pyproject.toml is the one source)

__version__ = _version()


def __getattr__(name: str):
    if name == "simulate":
        from suspension.simulation.engine import simulate
        return simulate
    raise AttributeError(name)
