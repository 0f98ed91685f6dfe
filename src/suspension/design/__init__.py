"""Design before a run: the T-S fuzzy H-infinity LMIs (26)-(28), their solution, the independent
certificate, diagnosis, design files and the design cache. One module a concept:

- :mod:`~suspension.design.spec`: :class:`HinfSpec`, the presets, the road energy of eq. (38);
- :mod:`~suspension.design.overrides`: a config's ``[design]`` table applied on top of a preset;
- :mod:`~suspension.design.lmis`: scaling and LMI assembly;
- :mod:`~suspension.design.solve`: the stages, per-rule Q, bisection on rho, :func:`synthesize`;
- :mod:`~suspension.design.certificate`: :func:`certify`, :func:`hinf_norm`;
- :mod:`~suspension.design.cascade`: the cascade certificate (plant + gains + linearized inner loop);
- :mod:`~suspension.design.diagnosis`: why the LMIs are infeasible;
- :mod:`~suspension.design.record`: the frozen :class:`Design` (gains, certificate, vehicle);
- :mod:`~suspension.design.files`: :func:`save_design` / :func:`load_design`, the same type;
- :mod:`~suspension.design.cache`: :class:`DesignCache`, which only applications create;
- :mod:`~suspension.design.shipped`: the presets' designs for the default car, shipped as package data.

The names below are imported on first use (PEP 562): loading a design file does not import the
solver, and the command line's start-up imports none of it.
"""

__all__ = ["HinfSpec", "PRESETS", "preset_spec", "check_rules", "Design", "synthesize", "certify", "hinf_norm",
           "diagnose", "save_design", "load_design", "check_design_vehicle", "DesignCache", "spec_hash",
           "DESIGN_FORMAT", "MATCH_RTOL", "SIMULATION_ONLY_FIELDS", "DesignError", "DesignFileError",
           "NotCertifiedError"]

# name -> the module that defines it
_LAZY = {"DesignCache": "cache", "certify": "certificate", "hinf_norm": "certificate", "diagnose": "diagnosis",
         **dict.fromkeys(("DESIGN_FORMAT", "MATCH_RTOL", "SIMULATION_ONLY_FIELDS", "check_design_vehicle",
                          "load_design", "save_design"), "files"),
         "Design": "record", "spec_hash": "record", "synthesize": "solve",
         **dict.fromkeys(("PRESETS", "HinfSpec", "check_rules", "preset_spec"), "spec")}


def __getattr__(name: str):
    if name in ("DesignError", "DesignFileError", "NotCertifiedError"):
        from suspension import exceptions

        return getattr(exceptions, name)
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"suspension.design.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'suspension.design' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
