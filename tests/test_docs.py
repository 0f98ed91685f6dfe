"""The docs hold: doctests of the modules that carry Examples run, the one validator and the one
table writer behave as documented, and every dotted code name in docs/*.md resolves."""

from __future__ import annotations

import doctest
import importlib
import math
import re
from pathlib import Path

import pytest

from shared import design_cache_dir
from suspension.exceptions import ParameterError
from suspension.outputs import table_text, write_table
from suspension.validation import check_number

DOCS = Path(__file__).resolve().parents[1] / "docs"
# The modules whose public entry points must carry numpydoc sections (test_public_entry_points_documented).
DOCUMENTED_MODULES = [
    "suspension.studies.study", "suspension.studies.sweep", "suspension.paper.reproduce", "suspension.paper.tradeoff",
    "suspension.analysis.innerloop", "suspension.analysis.plots", "suspension.analysis.closedloop",
    "suspension.analysis.frequency", "suspension.analysis.animation",
    "suspension.design", "suspension.design.spec", "suspension.design.overrides", "suspension.design.lmis",
    "suspension.design.solve",
    "suspension.design.certificate", "suspension.design.cascade", "suspension.design.diagnosis",
    "suspension.design.record",
    "suspension.design.files", "suspension.design.cache", "suspension.design.shipped", "suspension.design.presets",
    "suspension.design.h2", "suspension.model.comfort",
    "suspension.outputs", "suspension.inputs", "suspension.validation", "suspension.registry",
    "suspension.scenario", "suspension.exceptions",
    "suspension.simulation.results", "suspension.simulation.engine", "suspension.simulation.fastpath",
    "suspension.simulation.metrics", "suspension.simulation.names",
    "suspension.model.params", "suspension.model.plant", "suspension.model.road", "suspension.model.fuzzy",
    "suspension.model.batch", "suspension.model.stability",
    "suspension",  # re-exports model.params' records, the car, the roads, Results and simulate
    "suspension.actuators.base", "suspension.actuators.hydraulic", "suspension.actuators.records",
    "suspension.controllers.base", "suspension.controllers.pdc", "suspension.controllers.statefbk",
    "suspension.controllers.backstepping", "suspension.cli", "suspension.studies.compare", "suspension.studies.assess",
]
# Where every function in __all__ also needs an Examples section (the main entry points).
EXAMPLES_REQUIRED = ("suspension.studies.", "suspension.paper.", "suspension.analysis.",
                     "suspension.design.", "suspension.registry", "suspension.outputs", "suspension.scenario")
# Not checked yet: the compiled core and its driver, which the lead documents himself. Move a module to
# DOCUMENTED_MODULES once its entry points are documented, so the check holds it from then on; every
# module is in exactly one of the two lists.
DOCUMENTED_LATER = ["suspension.core", "suspension.simulation.run"]

# Every documented module's examples run (a module without any passes trivially).
DOCTEST_MODULES = list(DOCUMENTED_MODULES)


@pytest.fixture(scope="module")
def paper_design_cache(tmp_path_factory):
    """The design cache the other test modules share, holding the paper design, so an example that
    loads it (``DesignCache.from_environment()``) reads a file instead of solving for ~20 s."""
    import os

    from suspension.design import DesignCache, preset_spec
    from suspension.model.params import VehicleParams

    path = design_cache_dir(tmp_path_factory)
    old = os.environ.get("SUSPENSION_CACHE")
    os.environ["SUSPENSION_CACHE"] = str(path)
    DesignCache(path).get_or_solve(VehicleParams(), preset_spec("paper"))
    yield path
    if old is None:
        os.environ.pop("SUSPENSION_CACHE")
    else:
        os.environ["SUSPENSION_CACHE"] = old


@pytest.mark.parametrize("name", DOCTEST_MODULES)
def test_doctests(name, paper_design_cache):
    # no wall-time limit: a timed unit test fails on a loaded machine, not on a slow example
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0


@pytest.mark.parametrize(("kw", "value", "message"), [
    ({"lo": 0.0, "unit": "kg"}, -5.0, "x = -5.0: must be > 0 kg"),
    ({"lo": 0.0, "unit": "kg"}, "5", "x = '5': must be a number (kg)"),
    ({"lo": 0.0}, True, "x = True: must be a number (unitless)"),
    ({}, math.inf, "x = inf: must be a finite number"),
    ({"lo": 0.0, "strict": False}, -1, "x = -1: must be >= 0"),
    ({"lo": 0.0, "hi": 1.0}, 2.0, "x = 2.0: must be > 0 and <= 1"),
    ({"integer": True}, 2.5, "x = 2.5: must be a whole number"),
    ({"lo": 0.0, "whole": True}, math.nan, "x = nan: must be a finite number > 0"),
    ({"lo": 0.0, "strict": False, "unit": "m", "whole": True}, -1.0, "x = -1.0: must be a finite number >= 0 (m)"),
])
def test_check_number_refuses_in_one_form(kw, value, message):
    with pytest.raises(ParameterError, match=f"^{re.escape(message)}$"):
        check_number("x", value, **kw)


def test_check_number_accepts_and_returns_a_float():
    assert check_number("x", 3, lo=0.0, integer=True) == 3.0
    assert isinstance(check_number("x", 3), float)
    assert check_number("x", 0, lo=0.0, strict=False) == 0.0


def test_table_writer_columns_rows_and_missing(tmp_path):
    assert table_text({"a": [1.0, 0.1], "b": [2, None]}) == "a,b\n1.0,2\n0.1,\n"
    assert table_text([{"a": 1.5}, {"b": "x,y", "a": math.nan}]) == 'a,b\n1.5,\n,"x,y"\n'
    assert table_text({"a": [1.0]}, columns=["a"], missing="NA") == "a\n1.0\n"
    assert table_text([{"a": None}], missing="NA") == "a\nNA\n"
    with pytest.raises(ParameterError, match="must all have the same length"):
        table_text({"a": [1.0, 2.0], "b": [1.0]})
    p = write_table(tmp_path / "sub" / "t.csv", {"x": [0.1 + 0.2]})
    assert float(p.read_text().splitlines()[1]) == 0.1 + 0.2  # exact round trip


SECTION = re.compile(r"^\s*(Parameters|Attributes|Returns|Yields|Raises|Examples)\n\s*-{3,}\s*$", re.M)


def _raises_itself(func) -> bool:
    """Whether the function's own body (not a nested function's) has a ``raise`` statement."""
    import ast
    import inspect
    import textwrap

    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError, SyntaxError):
        return False

    def walk(node) -> bool:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
                continue
            if isinstance(child, ast.Raise) or walk(child):
                return True
        return False

    return walk(tree.body[0])


def missing_sections(obj, examples: bool) -> list[str]:
    """The numpydoc sections ``obj`` (a function or class) lacks: Parameters when it takes any,
    Returns (or Yields) when a function returns something, Raises when it raises itself, Examples
    when ``examples``."""
    import inspect

    doc = inspect.cleandoc(obj.__doc__ or "")  # its own: getdoc would lend a class its base's
    have = set(SECTION.findall(doc))
    if not doc.strip():
        return ["docstring"]
    out = []
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        sig = None
    if inspect.isclass(obj):
        if issubclass(obj, BaseException):
            return out  # an exception's docstring says when it is raised; its arguments are the message
        if sig is not None and sig.parameters and not {"Parameters", "Attributes"} & have:
            out.append("Parameters")
    else:
        if sig is not None and sig.parameters and "Parameters" not in have:
            out.append("Parameters")
        if sig is not None and sig.return_annotation not in (None, "None") and not {"Returns", "Yields"} & have:
            out.append("Returns")
        if _raises_itself(obj) and "Raises" not in have:
            out.append("Raises")
    if examples and "Examples" not in have:
        out.append("Examples")
    return out


def test_section_check_sees_a_missing_section():
    def good(x: int) -> int:
        """Double.

        Parameters
        ----------
        x : int

        Returns
        -------
        int

        Raises
        ------
        ValueError
            Negative ``x``.

        Examples
        --------
        >>> good(2)
        4
        """
        if x < 0:
            raise ValueError(x)
        return 2 * x

    def bad(x: int) -> int:
        """Double ``x``; Returns the result (a word in the text is not a section)."""
        if x < 0:
            raise ValueError(x)
        return 2 * x

    assert missing_sections(good, examples=True) == []
    assert missing_sections(bad, examples=True) == ["Parameters", "Returns", "Raises", "Examples"]
    assert missing_sections(bad, examples=False) == ["Parameters", "Returns", "Raises"]


def test_public_entry_points_documented():
    """Every function and class in ``__all__`` of the documented modules has its numpydoc sections."""
    import inspect

    gaps = []
    for name in DOCUMENTED_MODULES:
        mod = importlib.import_module(name)
        for attr in mod.__all__:
            obj = getattr(mod, attr)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            home = f"{obj.__module__}."
            examples = inspect.isfunction(obj) and home.startswith(EXAMPLES_REQUIRED)
            miss = missing_sections(obj, examples)
            if miss:
                gaps.append(f"{obj.__module__}.{obj.__qualname__}: {', '.join(miss)}")
    assert not sorted(set(gaps)), sorted(set(gaps))


def public_methods(cls) -> list[tuple[str, object]]:
    """The public methods ``cls`` defines itself (``__call__`` included), as plain functions; an
    override without a docstring of its own inherits its base's (numpydoc and Sphinx do so), so it is
    left out."""
    import inspect

    out = []
    for k, v in vars(cls).items():
        f = v.__func__ if isinstance(v, (classmethod, staticmethod)) else v
        if (k.startswith("_") and k != "__call__") or not inspect.isfunction(f):
            continue
        if not f.__doc__ and any(getattr(base, k, None) is not None and getattr(base, k).__doc__
                                 for base in cls.__mro__[1:]):
            continue
        out.append((k, f))
    return out


def test_public_methods_documented():
    """Every public method of a class in ``__all__`` of the documented modules has its numpydoc
    sections (``self`` / ``cls`` alone need no Parameters)."""
    import inspect

    gaps = []
    for name in DOCUMENTED_MODULES:
        mod = importlib.import_module(name)
        for attr in mod.__all__:
            cls = getattr(mod, attr)
            if not inspect.isclass(cls) or cls.__module__ != name or issubclass(cls, BaseException):
                continue
            for k, f in public_methods(cls):
                miss = missing_sections(f, examples=False)
                own = [p for p in inspect.signature(f).parameters if p not in ("self", "cls")]
                if "Parameters" in miss and not own:
                    miss.remove("Parameters")
                if miss:
                    gaps.append(f"{name}.{attr}.{k}: {', '.join(miss)}")
    assert not gaps, gaps


def test_method_check_sees_an_undocumented_method():
    class Base:
        def f(self, x: int) -> int:
            """Double.

            Parameters
            ----------
            x : int

            Returns
            -------
            int
            """
            return 2 * x

    class Child(Base):
        def f(self, x: int) -> int:  # inherits Base.f's docstring
            return 3 * x

        def g(self, x: int) -> int:
            return x

        def h(self) -> None:
            """Nothing to say but this."""

    assert [k for k, _ in public_methods(Child)] == ["g", "h"]
    assert missing_sections(dict(public_methods(Child))["g"], examples=False) == ["docstring"]


def test_every_module_is_documented_or_listed():
    import pkgutil

    import suspension

    with_all = {m.name for m in pkgutil.walk_packages(suspension.__path__, "suspension.")
                if hasattr(importlib.import_module(m.name), "__all__")} | {"suspension"}
    assert sorted(with_all - set(DOCUMENTED_MODULES) - set(DOCUMENTED_LATER)) == []  # a new module is checked
    assert set(DOCUMENTED_MODULES) & set(DOCUMENTED_LATER) == set()
    assert set(DOCUMENTED_MODULES) | set(DOCUMENTED_LATER) <= with_all


def documented_fields(cls) -> dict[str, str]:
    """Each entry of ``cls``'s own Parameters and Attributes sections: name -> its text (the entry
    line and its description), ``a, b : float`` giving both names."""
    import inspect

    doc = inspect.cleandoc(cls.__doc__ or "")
    parts = SECTION.split(doc)  # [text, header, body, header, body, ...]
    out: dict[str, str] = {}
    for header, body in zip(parts[1::2], parts[2::2], strict=True):
        if header not in ("Parameters", "Attributes"):
            continue
        names: list[str] = []
        for line in body.splitlines():
            m = re.match(r"^(\w+(?:, \w+)*) :", line)
            if m:
                names = m.group(1).split(", ")
                out.update({n: line for n in names})
            elif line.startswith(" ") and names:
                for n in names:
                    out[n] += "\n" + line
            elif line.strip():
                names = []
    return out


def record_fields(cls) -> list[str] | None:
    """The public fields of a dataclass or NamedTuple (``None`` for any other class)."""
    import dataclasses

    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls) if not f.name.startswith("_")]
    if issubclass(cls, tuple) and hasattr(cls, "_fields"):
        return list(cls._fields)
    return None


def test_field_check_sees_a_missing_field():
    from dataclasses import dataclass

    @dataclass
    class Rec:
        """A record.

        Attributes
        ----------
        a, b : float
            Two lengths (m).
        c : str
            A name.

        Examples
        --------
        >>> d : int
        """

        a: float
        b: float
        c: str
        d: int

    assert sorted(documented_fields(Rec)) == ["a", "b", "c"]
    assert "(m)" in documented_fields(Rec)["b"]
    assert [f for f in record_fields(Rec) if f not in documented_fields(Rec)] == ["d"]


def test_records_list_their_fields():
    """Every dataclass and NamedTuple in ``__all__`` of the documented modules names each of its
    fields in its Parameters or Attributes section, and each parameter record's entry carries the
    field's unit (its validation metadata), so the docstring cannot drift from the fields."""
    import dataclasses
    import inspect

    gaps = []
    for name in DOCUMENTED_MODULES:
        mod = importlib.import_module(name)
        for attr in mod.__all__:
            obj = getattr(mod, attr)
            if not inspect.isclass(obj) or obj.__module__ != name or record_fields(obj) is None:
                continue
            entries = documented_fields(obj)
            gaps += [f"{name}.{attr}.{f}: not listed" for f in record_fields(obj) if f not in entries]
            for f in dataclasses.fields(obj) if dataclasses.is_dataclass(obj) else ():
                unit = f.metadata.get("unit")
                if unit and f.name in entries and unit not in entries[f.name]:
                    gaps.append(f"{name}.{attr}.{f.name}: unit {unit} not in its entry")
    assert not gaps, gaps


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            fields = getattr(obj, "__dataclass_fields__", {})
            if attr in fields:
                return True
            if not hasattr(obj, attr) and isinstance(obj, type):
                try:  # an attribute set in __init__ (FullCar.T): look on a default instance
                    obj = obj()
                except TypeError:
                    return False
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


@pytest.mark.parametrize("doc", ["architecture.md", "symbols.md"])
def test_code_names_in_docs_resolve(doc):
    names = set(re.findall(r"`(suspension(?:\.\w+)+)", (DOCS / doc).read_text(encoding="utf-8")))
    assert names, doc
    missing = sorted(n for n in names if not _resolves(n))
    assert not missing, missing


def test_docs_do_not_cite_notes():
    for doc in DOCS.glob("*.md"):
        if doc.name != "assumptions.md":  # the shared copy, owned with the package data
            assert "NOTES.md" not in doc.read_text(encoding="utf-8"), doc.name


def test_check_number_null_numpy_and_long_values():
    import numpy as np

    assert check_number("x", None, lo=0.0, optional=True) is None
    with pytest.raises(ParameterError, match=r"^x = None: must be a finite number > 0$"):
        check_number("x", None, lo=0.0, whole=True)
    with pytest.raises(ParameterError, match=r"^x = -1\.0: must be null or a finite number > 0$"):
        check_number("x", -1.0, lo=0.0, whole=True, optional=True)
    with pytest.raises(ParameterError, match=r"^x = -0\.5: must be > 0$"):  # the number, not np.float64(...)
        check_number("x", np.float64(-0.5), lo=0.0)
    with pytest.raises(ParameterError, match=r"^x = \[0, 1, 2, .{40,56} \.\.\.: must be a number"):
        check_number("x", list(range(100)))  # a matrix does not fill the screen


def _study(head, params):
    from suspension.studies.study import parse_study

    return parse_study({"study": head, "parameters": params})


def _spec(**kw):
    from suspension.design.spec import HinfSpec

    return HinfSpec(**kw)


def _sample_rate(dt):
    from suspension.simulation.metrics import check_sample_rate

    return check_sample_rate(dt)


H = {"road.height_m": 0.05}


@pytest.mark.parametrize(("call", "args", "message"), [
    # every "finite and positive" check of the package speaks check_number's form
    (_study, ({"duration_s": -1.0}, H), "study: study.duration_s = -1.0: must be a finite number > 0"),
    (_study, ({"kind": "montecarlo", "samples": 2.5}, H),
     "study: study.samples = 2.5: must be a finite whole number > 0"),
    (_study, ({"kind": "montecarlo", "samples": 3, "seed": -1}, H),
     "study: study.seed = -1: must be a finite whole number >= 0 and <= 9.22337e+18"),
    (_study, ({}, {"road.height_m": math.inf}), "study: road.height_m = inf: must be a finite number"),
    (_sample_rate, (math.nan,), "dt = nan: must be a finite number > 0 (s)"),
    (_spec, (), "design.kappa = -2.0: must be a finite number > 0"),
])
def test_validators_speak_one_form(call, args, message):
    with pytest.raises(ParameterError, match=f"^{re.escape(message)}$"):
        call(*args, **({"kappa": -2.0} if call is _spec else {}))


def _python_blocks(path: Path) -> list[str]:
    """Every fenced ```python block of a markdown file, in order."""
    return re.findall(r"^```python\n(.*?)^```", path.read_text(encoding="utf-8"), re.S | re.M)


SNIPPETS = [(p.name, k, code) for p in [*sorted(DOCS.glob("*.md")), DOCS.parent / "README.md"]
            for k, code in enumerate(_python_blocks(p))]


def test_the_docs_have_python_snippets():
    assert {name for name, _, _ in SNIPPETS} >= {"architecture.md", "README.md"}


@pytest.mark.parametrize(("doc", "k", "code"), SNIPPETS, ids=[f"{d}-{k}" for d, k, _ in SNIPPETS])
def test_every_python_snippet_of_the_docs_runs_as_written(doc, k, code, tmp_path, paper_design_cache):
    """Each snippet is complete (its imports included): it runs alone as a script, in a fresh
    interpreter, from a scratch folder holding the examples."""
    import os
    import shutil
    import subprocess
    import sys

    shutil.copytree(DOCS.parent / "examples", tmp_path / "examples")
    env = {**os.environ, "SUSPENSION_CACHE": str(paper_design_cache)}
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, f"{doc} snippet {k}:\n{code}\nstderr:\n{r.stderr[-3000:]}"
