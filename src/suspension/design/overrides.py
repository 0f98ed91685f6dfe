"""The ``[design]`` table of a config: overrides of the H-infinity spec on top of a preset.

A command chooses a preset (``--preset``, default :data:`~suspension.design.spec.DEFAULT_PRESET`;
:func:`~suspension.design.preset_spec`); the config's ``[design]`` table
(:class:`~suspension.model.params.DesignOverrides`) then replaces some of its fields,
``dataclasses.replace(spec, **overrides)``. The keys allowed are found from
:class:`~suspension.design.HinfSpec` itself: every field whose type is a number, a bool or a
string (optional or not), but ``name``; and the sub-table ``[design.membership]`` for the fields of
its :class:`~suspension.model.fuzzy.Membership`. A field that is an object (``actuator``, ``arc``,
``rules``) or the preset's ``name`` is refused, saying where it is set instead. Types and ranges
are checked by HinfSpec's own validation, the messages naming ``design.<field>``. TOML has no null:
an optional field (``rho``, ``road_energy``, ``max_pole_radps``) is set to None with the string
``"none"``.

A spec with overrides is named ``<preset>+overrides``: the cache file, the design file's
``preset.name`` and the solve message say so, and its hash (the cache key) differs from the
preset's because its fields do; the run's provenance records the ``[design]`` table under
``config.design``.
"""

from __future__ import annotations

import typing
from dataclasses import fields, replace
from typing import Any

from suspension.design.spec import DEFAULT_PRESET, PRESETS, HinfSpec, preset_spec
from suspension.exceptions import ParameterError
from suspension.model.fuzzy import Membership
from suspension.model.params import Config, DesignOverrides, comment_lines, config_toml, toml_key, toml_value

__all__ = ["NONE", "NOT_SETTABLE", "settable_fields", "membership_fields", "apply_overrides",
           "check_overrides", "design_toml", "config_show_toml"]

#: The string that sets an optional field to None in TOML (which has no null).
NONE = "none"

#: Spec fields ``[design]`` refuses, and where each is set instead.
NOT_SETTABLE = {
    "name": "the preset's name (it keys the design cache); choose the preset with --preset",
    "actuator": "the cascade certificate checks the config's own actuator; set it in [actuator]",
    "arc": "the cascade certificate checks the config's own inner-loop gains; set them in [arc]",
    "rules": "the rule table is the controller's: fuzzy-hinf blends the 16 rules of Table 1, hinf one",
    "membership": "a table: set its fields in [design.membership]",
}

#: Unit and meaning of the spec fields known today, for ``config show`` (a new field shows without).
_DOCS = {
    "epsilon": ("", "saturation sector of Lemma 1, in (0, 1): forces up to sigma_n are covered as eps * u"),
    "kappa": ("", "weight kappa of Lemma 2 in the invariant-set LMI"),
    "rho": ("", "invariant-ellipsoid level; \"none\": taken from road_energy (eq. 38)"),
    "delta_m": ("m", "rattle-space bound of LMI (27): |deflection| <= delta on the invariant set"),
    "sigma_n": ("N", "force bound of LMI (28): |u| <= sigma on the invariant set"),
    "road_energy": ("m^2/s", "the design road's bound on the integral of |w|^2, sets rho when rho = \"none\""),
    "road_filter_rad_s": ("rad/s", "alpha of the design realization's road filter z0' = -alpha z0 + w"),
    "common_lyapunov": ("", "one Lyapunov matrix for every rule (the PDC blend is certified); false: one per rule"),
    "margin": ("", "strictness of the LMIs: imposed <= -2 margin I, certified <= -margin I"),
    "deflection_weight_per_s2": ("1/s^2", "with one Q per rule: the weight of a deflection-weighted rule's"
                                 " deflection"),
    "solver": ("", "the SDP solver, \"CLARABEL\" or \"SCS\""),
    "fallback": ("", "retry with SCS when Clarabel fails"),
    "max_pole_radps": ("rad/s", "pole region: every rule's closed-loop poles in |s| < max_pole_radps; \"none\":"
                       " no region"),
    "impose_pole_region": ("", "impose the pole region in the LMIs (true) or only certify it (false)"),
    "rule_form": ("", "\"per-rule\": each rule its own gain; \"two-gain\": a comfort gain and a clearance gain"
                  " (comfort + strut spring and damper) per corner, blended by one Lyapunov matrix;"
                  " \"whole-car\": rule 1 (every corner comfortable) the comfort gain, every other rule the"
                  " clearance gain"),
    "comfort_synthesis": ("", "how the gains are made: \"lmi\" (LMIs (26)-(28)) or \"h2\" (structured H2 on"
                          " ISO 8608 roads, then certified by the LMIs)"),
    "clearance_synthesis": ("", "with h2: the clearance gain by \"h2\" (its own bounds) or \"strut\" (comfort +"
                            " strut)"),
    "tyre_load_ratio": ("", "with h2: the comfort gain's RMS dynamic tyre load bound, x the passive car's per"
                        " corner and design speed"),
    "travel_ratio": ("", "with h2: the comfort gain's RMS travel bound, x the passive car's"),
    "clearance_tyre_load_ratio": ("", "with h2: the clearance gain's RMS dynamic tyre load bound, x passive"),
    "clearance_travel_ratio": ("", "with h2: the clearance gain's RMS travel bound, x passive"),
    "accel_weight": ("", "with h2: weight of the unweighted corner acceleration beside the Wk-weighted one"),
    "force_weight": ("", "with h2: weight of (force / force limit)^2 in the H2 cost"),
    "clearance_stiffness_n_per_m": ("N/m", "with two-gain: the strut spring the clearance gain adds"),
    "clearance_damping_ns_per_m": ("N*s/m", "with two-gain: the strut damper the clearance gain adds"),
    "low_m": ("m", "below this |deflection| a corner's rule weights acceleration fully"),
    "high_m": ("m", "above this |deflection| it weights deflection fully"),
    "shape": ("", "\"cosine\" (smooth) or \"linear\" between low_m and high_m"),
}

_SCALARS = (float, int, bool, str)


def _scalar_fields(cls: type, skip: typing.Collection[str] = ()) -> dict[str, tuple[type, bool]]:
    hints = typing.get_type_hints(cls)
    out: dict[str, tuple[type, bool]] = {}
    for f in fields(cls):
        if f.name in skip:
            continue
        args = typing.get_args(hints[f.name]) or (hints[f.name],)
        base = [a for a in args if a is not type(None)]
        if len(base) == 1 and base[0] in _SCALARS:
            out[f.name] = (base[0], type(None) in args)
    return out


def settable_fields() -> dict[str, tuple[type, bool]]:
    """The spec fields ``[design]`` may set: name -> (type, whether it may be None).

    Returns
    -------
    dict
        Every field of :class:`~suspension.design.HinfSpec` whose type is a number, bool or string,
        but those of :data:`NOT_SETTABLE`.

    Examples
    --------
    >>> settable_fields()["rho"], "name" in settable_fields(), "actuator" in settable_fields()
    ((<class 'float'>, True), False, False)
    """
    return _scalar_fields(HinfSpec, NOT_SETTABLE)


def membership_fields() -> dict[str, tuple[type, bool]]:
    """The fields ``[design.membership]`` may set: name -> (type, whether it may be None).

    Returns
    -------
    dict
        Every scalar field of :class:`~suspension.model.fuzzy.Membership`.

    Examples
    --------
    >>> sorted(membership_fields())
    ['high_m', 'low_m', 'shape']
    """
    return _scalar_fields(Membership)


def _value(value: Any, kind: type, optional: bool) -> Any:
    if optional and value == NONE:
        return None
    if isinstance(value, tuple):
        return list(value)
    return value


def _normal(value: Any, kind: type) -> Any:
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)  # 1 and 1.0 are one value: one spec, one cache key
    return value


def _changes(items: tuple[tuple[str, Any], ...], allowed: dict[str, tuple[type, bool]], where: str,
             refused: dict[str, str], cls: type) -> dict[str, Any]:
    fields_of = {f.name for f in fields(cls)}
    out = {}
    for key, value in items:
        if key in refused:
            raise ParameterError(f"{where}.{key}: not settable in [{where}]: {refused[key]}")
        if key in fields_of and key not in allowed:  # a field of another kind, e.g. one added later
            raise ParameterError(f"{where}.{key}: not settable in [{where}]: not a number, true/false or a"
                                 f" string; settable: {', '.join(sorted(allowed))}")
        if key not in allowed:
            raise ParameterError(f"{where}.{key}: unknown key; allowed: {', '.join(sorted(allowed))}"
                                 + (" and the table [design.membership]" if where == "design" else ""))
        out[key] = _value(value, *allowed[key])
    return out


def _replace(spec: HinfSpec, changes: dict[str, Any], mem: dict[str, Any]) -> HinfSpec:
    if mem:
        try:
            changes = {**changes, "membership": replace(spec.membership, **mem)}
        except ParameterError as exc:  # Membership names its fields "membership.<key>"
            raise ParameterError(f"design.{exc}") from None
    return replace(spec, **changes, name=f"{spec.name}+overrides")


def apply_overrides(spec: HinfSpec, overrides: DesignOverrides) -> HinfSpec:
    """``spec`` with the ``[design]`` overrides applied, checked by the spec's own validation.

    Parameters
    ----------
    spec : HinfSpec
        The preset's spec (:func:`~suspension.design.preset_spec`, or the registry's
        :func:`~suspension.registry.design_spec`).
    overrides : DesignOverrides
        The config's ``[design]`` table.

    Returns
    -------
    HinfSpec
        ``spec`` itself when there is no override; else a copy named ``<spec.name>+overrides``.

    Raises
    ------
    ParameterError
        An unknown or unsettable key (naming the allowed ones), or a value the spec refuses
        (``design.<field> = value: must be ...``, and on which preset), or a ``road_energy`` that
        would be unused because ``rho`` is set.

    Examples
    --------
    >>> from suspension.model.params import DesignOverrides
    >>> s = apply_overrides(preset_spec("paper"), DesignOverrides.from_dict({"kappa": 2e-4}))
    >>> s.kappa, s.name
    (0.0002, 'paper+overrides')
    >>> apply_overrides(preset_spec("paper"), DesignOverrides.from_dict({"delta_m": -1}))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: design.delta_m = -1: must be a finite number > 0 (with the [design] ...
    """
    if not overrides:
        return spec
    changes = _changes(overrides.values, settable_fields(), "design", NOT_SETTABLE, HinfSpec)
    mem = _changes(overrides.membership, membership_fields(), "design.membership", {}, Membership)
    on = f"(with the [design] overrides on the {spec.name!r} preset)"
    try:
        _replace(spec, changes, mem)  # checked as given: a message shows the value the user wrote
    except ParameterError as exc:
        raise ParameterError(f"{exc} {on}") from None
    kinds, mkinds = settable_fields(), membership_fields()
    out = _replace(spec, {k: _normal(v, kinds[k][0]) for k, v in changes.items()},
                   {k: _normal(v, mkinds[k][0]) for k, v in mem.items()})
    if changes.get("road_energy") is not None and out.rho is not None:
        raise ParameterError(f"design.road_energy = {changes['road_energy']!r}: unused while rho = {out.rho!r}"
                             f" {on}; set rho = \"{NONE}\" to take rho from the road energy")
    return out


def check_overrides(cfg: Config, preset: str | None = None) -> None:
    """Refuse a ``[design]`` table before any work: on ``preset``, or one that no preset takes.

    The preset's spec for ``cfg`` (:func:`~suspension.design.preset_spec` with its vehicle,
    actuator and ARC) gets the overrides (:func:`apply_overrides`); nothing is solved. Without
    ``preset`` (a config read before the command's preset is known) an unknown or unsettable key
    or a value is refused when every preset refuses it, with the default preset's message; a value
    only some presets take (``rho = "none"``: not with the two-gain ``clearance``) is refused when
    the spec of the preset chosen is made (:func:`~suspension.registry.design_spec`).

    Parameters
    ----------
    cfg : Config
    preset : str, optional
        The preset the overrides are applied to.

    Returns
    -------
    None

    Raises
    ------
    ParameterError
        See :func:`apply_overrides`.

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> check_overrides(Config.from_dict({"design": {"epsilon": 0.9}}))
    >>> check_overrides(Config.from_dict({"design": {"gamma": 1.0}}))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: design.gamma: unknown key; allowed: accel_weight, ...
    """
    if not cfg.design:
        return
    if preset is not None:
        _check_membership(apply_overrides(_preset(preset, cfg), cfg.design), cfg)
        return
    errors = {}
    for name in PRESETS:
        try:
            spec = apply_overrides(_preset(name, cfg), cfg.design)
        except ParameterError as exc:
            errors[name] = exc
            continue
        _check_membership(spec, cfg)
        return
    raise errors.get(DEFAULT_PRESET, next(iter(errors.values())))


def _check_membership(spec: HinfSpec, cfg: Config) -> None:
    """Breakpoints given in [design.membership] must lie within the vehicle's rattle limit."""
    from suspension.model.fuzzy import check_membership_for

    if dict(cfg.design.membership):
        check_membership_for(spec.membership, cfg.vehicle, "design.membership")


def _preset(name: str, cfg: Config) -> HinfSpec:
    return preset_spec(name, cfg.vehicle, cfg.actuator.force_limit_n, actuator=cfg.actuator, arc=cfg.arc)


def design_toml(cfg: Config, preset: str = DEFAULT_PRESET) -> str:
    """The ``[design]`` table for ``config show``: the overrides set, as values; every other
    settable field commented out with ``preset``'s value for ``cfg`` (and the other presets' where
    they differ), its unit and meaning.

    Uncommenting a line makes it an override; the text loads back to the same overrides.

    Parameters
    ----------
    cfg : Config
    preset : str
        The preset whose values are shown (default :data:`~suspension.design.spec.DEFAULT_PRESET`,
        the commands' default).

    Returns
    -------
    str
        ``[design]`` then ``[design.membership]``.

    Raises
    ------
    ParameterError
        ``cfg.design`` refused on ``preset`` (:func:`check_overrides`) or an unknown ``preset``.

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> text = design_toml(Config.from_dict({"design": {"kappa": 2e-4}}), "paper")
    >>> "kappa = 0.0002  # override; paper preset: 0.00016" in text, "# epsilon = 0.96" in text
    (True, True)
    """
    check_overrides(cfg, preset)
    specs = {p: _preset(p, cfg) for p in (preset, *(q for q in PRESETS if q != preset))}
    set_values, set_mem = dict(cfg.design.values), dict(cfg.design.membership)
    lines = comment_lines(
        "[design]: overrides of the H-infinity design spec (design.HinfSpec), applied on top of the preset a"
        f" command chooses (--preset {' | '.join(PRESETS)}; default {DEFAULT_PRESET}). A commented line keeps"
        f" the preset's value: shown is the {preset} preset's for this config (the other presets' where they"
        " differ); uncomment a line to override it. An optional value is set to None with \"none\". Not"
        f" settable here: {', '.join(k for k in NOT_SETTABLE if k != 'membership')}.")
    lines += [
        "[design]",
    ]

    def block(table: dict[str, tuple[type, bool]], given: dict[str, Any], get) -> list[str]:
        out = []
        for key in table:
            unit, doc = _DOCS.get(key, ("", ""))
            base = get(specs[preset], key)
            others = [f"{q} preset: {toml_value(get(s, key))}" for q, s in specs.items()
                      if q != preset and get(s, key) != base]
            out += comment_lines("; ".join(x for x in (doc, *others) if x))
            where = f"{unit}; " if unit else ""
            if key in given:
                out.append(f"{toml_key(key)} = {toml_value(given[key])}  # {where}override; {preset} preset:"
                           f" {toml_value(base)}")
            else:
                out.append(f"# {toml_key(key)} = {toml_value(base)}" + (f"  # {unit}" if unit else ""))
        return out

    lines += block(settable_fields(), set_values, lambda s, k: getattr(s, k))
    lines += ["", "[design.membership]"]
    lines += block(membership_fields(), set_mem, lambda s, k: getattr(s.membership, k))
    return "\n".join(lines) + "\n"


def config_show_toml(cfg: Config, preset: str = DEFAULT_PRESET) -> str:
    """The full effective configuration as commented TOML (``suspension config show``).

    Every table and field with its value, unit and default (:func:`~suspension.model.params.config_toml`),
    and ``[design]`` as :func:`design_toml` writes it. Saved to a file it is a config that
    :func:`~suspension.model.params.load_config` reads back to ``cfg``.

    Parameters
    ----------
    cfg : Config
    preset : str
        The preset whose spec ``[design]`` shows (default
        :data:`~suspension.design.spec.DEFAULT_PRESET`).

    Returns
    -------
    str

    Raises
    ------
    ParameterError
        ``cfg.design`` refused (:func:`check_overrides`).

    Examples
    --------
    >>> import tomllib
    >>> from suspension.model.params import Config
    >>> cfg = Config.from_dict({"lqr": {"force_ref_n": 500.0}, "design": {"membership": {"high_m": 0.075}}})
    >>> Config.from_dict(tomllib.loads(config_show_toml(cfg))) == cfg
    True
    """
    from suspension.outputs import version

    head = [f"# The effective configuration (suspension {version()}): every table and field, its value, unit",
            "# and default. Save it to a file, edit it and pass it with --config. SI units throughout.", "", ""]
    return "\n".join(head) + config_toml(cfg, design_section=design_toml(cfg, preset))
