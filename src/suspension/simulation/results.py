"""Simulation results: time and named signals with units, for a batch of scenarios.

A corner signal has shape ``(T, N, 4)`` (time, scenario, corner FR FL RR RL); a body signal
``(T, N)``. In a CSV every corner signal ``name`` becomes four columns ``name_FR`` ... ``name_RL``.

A scenario whose integration diverged (non-finite or exploding state) has a :class:`Failure` in
:attr:`Results.failures` and NaN samples from the failure on; its status is not "ok", and
:meth:`Results.check`, :func:`suspension.simulation.metrics.metrics` and the CSV writers raise
:class:`~suspension.exceptions.DivergedError` for it rather than return numbers.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from suspension.exceptions import (
    DivergedError,
    MissingDependencyError,
    ParameterError,
    ParameterKeyError,
    ParameterTypeError,
)
from suspension.model.params import CORNERS
from suspension.outputs import file_mode, table_text, to_json, write_table
from suspension.validation import check_array, check_index, check_number, check_path, short_repr

__all__ = ["Results", "Failure", "SIGNAL_UNITS", "TIMESERIES_FORMATS", "check_timeseries_format", "load_npz"]

TIMESERIES_FORMATS: tuple[str, ...] = ("csv", "npz", "parquet")  # what :meth:`Results.write` writes

SIGNAL_UNITS: dict[str, str] = {
    "body_accel": "m/s^2", "deflection": "m", "deflection_rate": "m/s", "tyre_deflection": "m", "road": "m",
    "force": "N",
    "force_desired": "N", "tyre_load": "N", "bumpstop_force": "N", "wheel_accel": "m/s^2",
    "heave_accel": "m/s^2", "pitch_accel": "rad/s^2", "roll_accel": "rad/s^2",
    "heave": "m", "pitch": "rad", "roll": "rad",
    "spool": "m", "theta_hat": "N/m^5", "force_filtered": "N",
}


@dataclass(frozen=True)
class Failure:
    """Why and when a scenario stopped.

    Attributes
    ----------
    time_s : float
        The time of the first bad state (s).
    reason : str
        What was wrong (``"non-finite state"``, ...).

    Examples
    --------
    >>> str(Failure(1.2345, "non-finite state"))
    'diverged at t = 1.234 s: non-finite state'
    """

    time_s: float
    reason: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", check_number("time_s", self.time_s, lo=0.0, strict=False, unit="s",
                                                        whole=True))
        if not isinstance(self.reason, str):
            raise ParameterTypeError(f"reason = {short_repr(self.reason)}: must be a str")

    def __str__(self) -> str:
        return f"diverged at t = {self.time_s:.4g} s: {self.reason}"


@dataclass
class Results:
    """The recorded signals of a batch of scenarios.

    Attributes
    ----------
    time_s : ndarray (T,)
        Sample times (s).
    signals : dict of str to ndarray
        ``(T, N, 4)`` per corner signal, ``(T, N)`` per body signal.
    units : dict of str to str
        Each signal's unit (:data:`SIGNAL_UNITS`).
    labels : list of str
        One label per scenario.
    meta : dict
        How the run was made (engine, step, ...); a list with one entry per scenario is split by
        :meth:`scenario`.
    failures : list of Failure or None
        ``None`` per scenario that ran to the end, else its :class:`Failure`; an empty list means
        every scenario is ok.

    Examples
    --------
    >>> import numpy as np
    >>> res = Results(np.array([0.0, 0.5]), {"heave": np.array([[0.1, 0.3], [0.2, 0.4]])}, {"heave": "m"},
    ...               ["a", "b"], failures=[None, Failure(0.5, "non-finite state")])
    >>> res.n_scenarios, res.status
    (2, ['ok', 'diverged at t = 0.5 s: non-finite state'])
    >>> res.scenario(0)["heave"][:, 0].tolist()
    [0.1, 0.2]
    """

    time_s: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str]
    labels: list[str]
    meta: dict[str, Any] = field(default_factory=dict)
    failures: list[Failure | None] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.time_s = check_array("time_s", self.time_s, ndim=1, finite=False)
        if isinstance(self.labels, (str, bytes)) or not isinstance(self.labels, (list, tuple)) \
                or not all(isinstance(x, str) for x in self.labels):
            raise ParameterTypeError(f"labels = {short_repr(self.labels)}: must be a list of str, one per scenario")
        self.labels = list(self.labels)
        for name, kind in (("signals", dict), ("units", dict), ("meta", dict), ("failures", list)):
            if not isinstance(getattr(self, name), kind):
                raise ParameterTypeError(f"{name} = {short_repr(getattr(self, name))}: must be a {kind.__name__}")
        t, n = self.time_s.size, len(self.labels)
        for name, v in self.signals.items():
            if not isinstance(v, np.ndarray) or v.ndim not in (2, 3) or v.shape[:2] != (t, n) or \
                    (v.ndim == 3 and v.shape[2] != 4):
                raise ParameterError(f"signals[{name!r}] of shape {np.shape(v)}: must be ({t}, {n}, 4) per corner or"
                                     f" ({t}, {n}) (samples, scenarios)")
            if name not in self.units:
                raise ParameterError(f"units: no unit for signal {name!r}")
        if self.failures and (len(self.failures) != n or
                              not all(f is None or isinstance(f, Failure) for f in self.failures)):
            raise ParameterError(f"failures: must be empty or one Failure or None per scenario ({n})")

    @property
    def n_scenarios(self) -> int:
        return len(self.labels)

    def failure(self, i: int) -> Failure | None:
        """The :class:`Failure` of scenario ``i``, or ``None`` if it ran to the end.

        Parameters
        ----------
        i : int
            The scenario.

        Returns
        -------
        Failure or None
        """
        i = check_index("i", i, self.n_scenarios)
        return self.failures[i] if self.failures else None

    @property
    def status(self) -> list[str]:
        """Per scenario ``"ok"``, or the reason it stopped (``"diverged at t = 1.234 s: ..."``)."""
        return ["ok" if self.failure(i) is None else str(self.failure(i)) for i in range(self.n_scenarios)]

    def check(self, i: int | None = None) -> None:
        """Raise :class:`~suspension.exceptions.DivergedError` if scenario ``i`` (default: any
        scenario) did not run to the end; its samples are not a result.

        Parameters
        ----------
        i : int, optional
            The scenario; ``None``: every scenario, the first failure raised.

        Raises
        ------
        DivergedError
            The scenario stopped early (its index, time, reason and label in the message).
        """
        for j in range(self.n_scenarios) if i is None else (check_index("i", i, self.n_scenarios),):
            f = self.failure(j)
            if f is not None:
                raise DivergedError(j, f.time_s, f.reason, self.labels[j])

    def __getitem__(self, name: str) -> np.ndarray:
        if not isinstance(name, str) or name not in self.signals:
            raise ParameterKeyError(f"signal {short_repr(name)}: not recorded in this run; it has"
                                    f" {', '.join(self.signals) or 'no signals'}")
        return self.signals[name]

    def scenario(self, i: int) -> Results:
        """The results of scenario ``i`` alone (a batch of one).

        Parameters
        ----------
        i : int
            The scenario.

        Returns
        -------
        Results
            Its signals ``(T, 1, ...)``, label, failure and per-scenario meta entries.
        """
        i = check_index("i", i, self.n_scenarios)
        meta = {k: ([v[i]] if isinstance(v, list) and len(v) == self.n_scenarios else v)
                for k, v in self.meta.items()}
        return Results(self.time_s, {k: v[:, i:i + 1] for k, v in self.signals.items()},
                       dict(self.units), [self.labels[i]], meta, [self.failure(i)])

    def decimated(self, step: int) -> Results:
        """Every ``step``-th sample (the first, then every ``step``-th), for smaller files.

        Parameters
        ----------
        step : int
            Keep one sample in ``step``, a whole number >= 1 (1: all of them).

        Returns
        -------
        Results
            The same signals, units, labels and failures at ``time_s[::step]``; ``meta["decimate"]``
            records ``step``.

        Raises
        ------
        ParameterError
            ``step`` is not a whole number >= 1.

        Examples
        --------
        >>> import numpy as np
        >>> res = Results(np.arange(5) * 0.1, {"heave": np.arange(5.0)[:, None]}, {"heave": "m"}, ["a"])
        >>> d = res.decimated(2)
        >>> d.time_s.tolist(), d["heave"][:, 0].tolist(), d.meta["decimate"]
        ([0.0, 0.2, 0.4], [0.0, 2.0, 4.0], 2)
        """
        step = int(check_number("decimate", step, lo=1.0, strict=False, integer=True, whole=True))
        return Results(self.time_s[::step], {k: v[::step] for k, v in self.signals.items()}, dict(self.units),
                       list(self.labels), {**self.meta, "decimate": step}, list(self.failures))

    def columns(self, i: int = 0) -> dict[str, np.ndarray]:
        """Flat columns of scenario ``i``: ``time_s``, ``name_<C>`` per corner, ``name`` per body.

        Parameters
        ----------
        i : int
            The scenario.

        Returns
        -------
        dict of str to ndarray (T,)

        Raises
        ------
        DivergedError
            Scenario ``i`` did not run to the end.
        """
        i = check_index("i", i, self.n_scenarios)
        self.check(i)
        cols = {"time_s": self.time_s}
        for name, v in self.signals.items():
            if v.ndim == 3:
                for c, corner in enumerate(CORNERS):
                    cols[f"{name}_{corner}"] = v[:, i, c]
            else:
                cols[name] = v[:, i]
        return cols

    def column_units(self) -> dict[str, str]:
        """The unit of every column of :meth:`columns`.

        Returns
        -------
        dict of str to str
        """
        units = {"time_s": "s"}
        for name, v in self.signals.items():
            if v.ndim == 3:
                units.update({f"{name}_{c}": self.units[name] for c in CORNERS})
            else:
                units[name] = self.units[name]
        return units

    def to_xarray(self) -> Any:
        """The batch as an ``xarray.Dataset``: the labelled-array form of scientific Python.

        One variable per signal, ``(scenario, time, corner)`` for a corner signal and ``(scenario, time)``
        for a body one, with coordinates ``scenario`` (the labels), ``time`` (s) and ``corner`` (FR, FL,
        RR, RL), and a ``status`` per scenario (``"ok"`` or why it stopped; a stopped scenario's samples
        are NaN from then on). Each variable's ``attrs`` hold its ``units`` and ``long_name``; the
        dataset's ``attrs`` the run's meta (numbers and text as they are, the rest as JSON under
        ``suspension_meta``). The arrays are views of the signals, not copies. xarray is optional:
        ``pip install xarray``.

        Returns
        -------
        xarray.Dataset

        Raises
        ------
        MissingDependencyError
            xarray is not installed (the message says what to install).

        Examples
        --------
        >>> import numpy as np
        >>> res = Results(np.array([0.0, 0.5]), {"heave": np.array([[0.1], [0.2]])}, {"heave": "m"}, ["a"])
        >>> ds = res.to_xarray()
        >>> dict(ds.sizes), ds["heave"].attrs["units"], ds["heave"].sel(scenario="a").values.tolist()
        ({'scenario': 1, 'time': 2}, 'm', [0.1, 0.2])
        """
        try:
            import xarray as xr
        except ImportError:
            raise MissingDependencyError("Results.to_xarray needs xarray, which is not installed: pip install"
                                         " xarray (or pip install 'suspension[xarray]')") from None
        from suspension.simulation.names import SIGNAL_DESCRIPTIONS

        data = {}
        for name, v in self.signals.items():
            dims = ("scenario", "time", "corner") if v.ndim == 3 else ("scenario", "time")
            data[name] = xr.Variable(dims, np.swapaxes(v, 0, 1),
                                     attrs={"units": self.units[name],
                                            "long_name": SIGNAL_DESCRIPTIONS.get(name, name)})
        coords = {"scenario": ("scenario", list(self.labels)),
                  "time": ("time", self.time_s, {"units": "s", "long_name": "time"}),
                  "status": ("scenario", self.status)}
        if any(v.ndim == 3 for v in self.signals.values()):
            coords["corner"] = ("corner", list(CORNERS))
        plain = {k: v for k, v in self.meta.items() if isinstance(v, (str, int, float)) and not isinstance(v, bool)}
        rest = {k: v for k, v in self.meta.items() if k not in plain}
        attrs = {**plain, "suspension_meta": json.dumps(rest, default=str)} if rest else plain
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def csv_text(self, i: int = 0) -> str:
        """CSV text of scenario ``i`` (the one table writer, :func:`suspension.outputs.table_text`).

        Parameters
        ----------
        i : int
            The scenario.

        Returns
        -------
        str
            Header ``time_s,<signal>...`` (see :meth:`columns`) and one line per sample, every
            value as the shortest text that reads back to the same float.

        Raises
        ------
        DivergedError
            Scenario ``i`` did not run to the end.

        Examples
        --------
        >>> import numpy as np
        >>> res = Results(np.array([0.0, 0.5]), {"heave": np.array([[0.1], [0.2]])}, {"heave": "m"}, ["a"])
        >>> print(res.csv_text(), end="")
        time_s,heave
        0.0,0.1
        0.5,0.2
        """
        # every column as float: one type per column whatever dtype a signal was recorded in
        return table_text({k: np.asarray(v, dtype=float) for k, v in self.columns(i).items()})

    def to_csv(self, path: str | Path, i: int = 0) -> Path:
        """Write scenario ``i`` as CSV (SI units; see :meth:`column_units`) atomically.

        Parameters
        ----------
        path : str or Path
            The CSV file (its folder is created if missing).
        i : int
            The scenario.

        Returns
        -------
        Path
            ``path``.

        Raises
        ------
        DivergedError
            Scenario ``i`` did not run to the end (nothing is written).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> import numpy as np
        >>> res = Results(np.array([0.0]), {"heave": np.array([[0.1]])}, {"heave": "m"}, ["a"])
        >>> res.to_csv(pathlib.Path(tempfile.mkdtemp()) / "t.csv").read_text()
        'time_s,heave\\n0.0,0.1\\n'
        """
        check_path("path", path)
        return write_table(path, {k: np.asarray(v, dtype=float) for k, v in self.columns(i).items()})

    def to_npz(self, path: str | Path, provenance: dict[str, Any] | None = None) -> None:
        """Write the whole batch to a compressed NPZ; :func:`load_npz` reads it back.

        Arrays ``time_s`` and ``sig_<name>`` (the signals' own shapes, ``(T, N, 4)`` or ``(T, N)``);
        ``__header__`` is a JSON string with ``units``, ``labels``, ``meta``, ``failures`` and
        ``provenance``.

        Parameters
        ----------
        path : str or Path
            The file.
        provenance : dict, optional
            How the run was made (:func:`suspension.outputs.provenance`), stored in the header.
        """
        check_path("path", path)
        failures = [None if f is None else [f.time_s, f.reason] for f in
                    (self.failure(i) for i in range(self.n_scenarios))]
        header = json.dumps({"units": self.units, "labels": self.labels, "meta": self.meta,
                             "failures": failures, "provenance": provenance})
        with open(path, "wb") as fh:
            np.savez_compressed(fh, time_s=self.time_s, __header__=np.array(header),
                                **{f"sig_{k}": v for k, v in self.signals.items()})

    def to_parquet(self, path: str | Path, i: int = 0, provenance: dict[str, Any] | None = None) -> Path:
        """Write scenario ``i`` as a Parquet table (pyarrow): the columns of :meth:`columns` as float64.

        Each field's metadata holds its ``unit`` (:meth:`column_units`); the table's metadata
        ``suspension_units`` (all units, JSON) and ``suspension_provenance`` (``provenance``, JSON).

        Parameters
        ----------
        path : str or Path
            The file, written through a temporary file and a rename.
        i : int
            The scenario.
        provenance : dict, optional
            How the run was made (:func:`suspension.outputs.provenance`).

        Returns
        -------
        Path
            ``path``.

        Raises
        ------
        DivergedError
            Scenario ``i`` did not run to the end (nothing is written).
        MissingDependencyError
            pyarrow is not installed.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> import numpy as np, pyarrow.parquet as pq
        >>> res = Results(np.array([0.0, 0.5]), {"heave": np.array([[0.1], [0.2]])}, {"heave": "m"}, ["a"])
        >>> table = pq.read_table(res.to_parquet(pathlib.Path(tempfile.mkdtemp()) / "t.parquet"))
        >>> table.column("heave").to_pylist(), table.schema.field("heave").metadata[b"unit"]
        ([0.1, 0.2], b'm')
        """
        check_timeseries_format("parquet")
        check_path("path", path)
        import pyarrow as pa
        import pyarrow.parquet as pq

        cols = self.columns(i)
        units = self.column_units()
        fields = [pa.field(k, pa.float64(), metadata={"unit": units[k]}) for k in cols]
        schema = pa.schema(fields, metadata={"suspension_units": to_json(units, indent=None),
                                             "suspension_provenance": to_json(provenance, indent=None)})
        table = pa.table([pa.array(np.asarray(v, dtype=float)) for v in cols.values()], schema=schema)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        try:
            pq.write_table(table, tmp)
            os.chmod(tmp, file_mode())
            os.replace(tmp, path)
        except BaseException as exc:
            tmp.unlink(missing_ok=True)
            if isinstance(exc, OSError) and exc.filename is None:
                exc.filename = str(path)  # pyarrow's write errors name no file: this is the one
            raise
        return path

    def write(self, path: str | Path, fmt: str = "csv", i: int = 0,
              provenance: dict[str, Any] | None = None) -> Path:
        """Write scenario ``i`` in one of :data:`TIMESERIES_FORMATS`.

        ``csv``: :meth:`to_csv` (units in :meth:`column_units`, which ``metrics.json`` records);
        ``npz``: :meth:`to_npz` of the scenario alone (units and provenance in its header);
        ``parquet``: :meth:`to_parquet` (units per field, provenance in the table metadata).

        Parameters
        ----------
        path : str or Path
            The file.
        fmt : str
            ``"csv"``, ``"npz"`` or ``"parquet"``.
        i : int
            The scenario.
        provenance : dict, optional
            How the run was made; stored in the NPZ header and the Parquet metadata (a CSV has no
            room for it: ``metrics.json`` carries it).

        Returns
        -------
        Path
            ``path``.

        Raises
        ------
        ParameterError
            An unknown ``fmt``.
        MissingDependencyError
            ``parquet`` without pyarrow.
        DivergedError
            Scenario ``i`` did not run to the end (nothing is written).

        Examples
        --------
        >>> import tempfile, pathlib
        >>> import numpy as np
        >>> res = Results(np.array([0.0]), {"heave": np.array([[0.1]])}, {"heave": "m"}, ["a"])
        >>> back = load_npz(res.write(pathlib.Path(tempfile.mkdtemp()) / "t.npz", "npz"))
        >>> back["heave"].tolist()
        [[0.1]]
        """
        check_timeseries_format(fmt, "fmt")
        check_path("path", path)
        self.check(i)
        if fmt == "csv":
            return self.to_csv(path, i)
        if fmt == "parquet":
            return self.to_parquet(path, i, provenance)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.scenario(i).to_npz(path, provenance)
        return path


def check_timeseries_format(fmt: str, option: str = "--format") -> str:
    """Refuse a time-series format :meth:`Results.write` cannot write here, before any work.

    Parameters
    ----------
    fmt : str
        ``"csv"``, ``"npz"`` or ``"parquet"``.
    option : str
        The name the message gives the value (``--format`` on the command line).

    Returns
    -------
    str
        ``fmt``.

    Raises
    ------
    ParameterError
        ``fmt`` is not one of :data:`TIMESERIES_FORMATS`.
    MissingDependencyError
        ``parquet`` and pyarrow is not installed (the message says what to install).

    Examples
    --------
    >>> check_timeseries_format("npz")
    'npz'
    >>> check_timeseries_format("xlsx")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: --format = 'xlsx': must be one of csv, npz, parquet
    """
    if not isinstance(fmt, str) or fmt not in TIMESERIES_FORMATS:
        raise ParameterError(f"{option} = {fmt!r}: must be one of {', '.join(TIMESERIES_FORMATS)}")
    if fmt == "parquet":
        import importlib.util

        if importlib.util.find_spec("pyarrow") is None:
            raise MissingDependencyError(f"{option} = 'parquet' needs pyarrow, which is not installed:"
                                         " pip install pyarrow (or use --format csv or npz)")
    return fmt


def load_npz(path: str | Path) -> Results:
    """Read a batch written by :meth:`Results.to_npz` (failures included).

    Parameters
    ----------
    path : str or Path
        The NPZ file.

    Returns
    -------
    Results

    Raises
    ------
    ParameterError
        ``path`` not a path (``ParameterTypeError``), a file that cannot be read, is not an NPZ
        or not one :meth:`Results.to_npz` wrote (another program's arrays), naming the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> res = Results(np.array([0.0]), {"heave": np.array([[0.1]])}, {"heave": "m"}, ["a"],
    ...               failures=[Failure(0.0, "non-finite state")])
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.npz"
    >>> res.to_npz(path)
    >>> back = load_npz(path)
    >>> back.labels, back.status, back["heave"].tolist()
    (['a'], ['diverged at t = 0 s: non-finite state'], [[0.1]])
    """
    import zipfile

    from suspension.inputs import check_input_file

    check_path("path", path)
    where = f"results file {str(path)!r}"
    check_input_file(path, "results", 0)  # a regular file (np.load would wait forever on a FIFO)
    try:
        with np.load(path, allow_pickle=False) as z:
            if not hasattr(z, "files") or "__header__" not in z.files or "time_s" not in z.files:
                raise ParameterError(f"{where}: not a results file written by Results.to_npz (no __header__ and"
                                     " time_s arrays)")
            header = json.loads(str(z["__header__"]))
            if not isinstance(header, dict) or not {"units", "labels", "meta"} <= set(header):
                raise ParameterError(f"{where}: its __header__ is not the one Results.to_npz writes")
            sig = {k[4:]: z[k] for k in z.files if k.startswith("sig_")}
            failures = [None if f is None else Failure(float(f[0]), str(f[1])) for f in header.get("failures", [])]
            return Results(z["time_s"], sig, header["units"], header["labels"], header["meta"], failures)
    except ParameterError as exc:  # a header or array that Results refuses: said with the file
        raise (exc if str(exc).startswith(where) else ParameterError(f"{where}: {exc}")) from None
    except OSError as exc:
        raise ParameterError(f"{where}: cannot be read ({exc.strerror or exc})") from None
    except (zipfile.BadZipFile, ValueError, EOFError, KeyError, TypeError, IndexError) as exc:
        raise ParameterError(f"{where}: not an NPZ file written by Results.to_npz ({exc})") from None
