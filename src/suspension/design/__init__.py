"""Design before a run: the T-S fuzzy H-infinity LMIs (26)-(28), their solution, the independent
certificate, diagnosis, design files and the design cache. One module a concept:

- :mod:`~suspension.design.spec`: :class:`HinfSpec`, the presets, the road energy of eq. (38);
- :mod:`~suspension.design.overrides`: a config's ``[design]`` table applied on top of a preset;
- :mod:`~suspension.design.lmis`: scaling and LMI assembly;
- :mod:`~suspension.design.solve`: the stages, per-rule Q, bisection on rho, :func:`synthesize`;
- :mod:`~suspension.design.certificate`: :func:`certify`, :func:`hinf_norm`;
- :mod:`~suspension.design.cascade`: the cascade certificate (plant + gains + linearized inner loop);
- :mod:`~suspension.design.diagnose`: why the LMIs are infeasible;
- :mod:`~suspension.design.record`: the frozen :class:`Design` (gains, certificate, vehicle);
- :mod:`~suspension.design.files`: :func:`save_design` / :func:`load_design`, the same type;
- :mod:`~suspension.design.cache`: :class:`DesignCache`, which only applications create.
"""

from suspension.design.cache import DesignCache
from suspension.design.certificate import certify, hinf_norm
from suspension.design.diagnose import diagnose
from suspension.design.files import (
    DESIGN_FORMAT,
    MATCH_RTOL,
    SIMULATION_ONLY_FIELDS,
    check_design_vehicle,
    load_design,
    save_design,
)
from suspension.design.record import Design, spec_hash
from suspension.design.solve import synthesize
from suspension.design.spec import PRESETS, HinfSpec, check_rules, preset_spec
from suspension.exceptions import DesignError, DesignFileError, NotCertifiedError

__all__ = ["HinfSpec", "PRESETS", "preset_spec", "check_rules", "Design", "synthesize", "certify", "hinf_norm",
           "diagnose", "save_design", "load_design", "check_design_vehicle", "DesignCache", "spec_hash",
           "DESIGN_FORMAT", "MATCH_RTOL", "SIMULATION_ONLY_FIELDS", "DesignError", "DesignFileError",
           "NotCertifiedError"]
