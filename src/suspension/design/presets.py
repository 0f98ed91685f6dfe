"""The design presets' names, apart from their specs (:func:`suspension.design.spec.preset_spec`) so
the command line can offer them without importing numpy or the design layer."""

__all__ = ["PRESETS", "DEFAULT_PRESET"]

#: The design presets :func:`~suspension.design.spec.preset_spec` knows.
PRESETS = ("balanced", "clearance", "paper", "physical")
#: What ``fuzzy-hinf`` (and ``hinf``, its comfort rule alone) use when no preset is named.
DEFAULT_PRESET = "balanced"
