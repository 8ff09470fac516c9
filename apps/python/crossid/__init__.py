"""crossid in Python: the workbench's library, imported.

Readers for every log format crossid reads (crossid text logs, PX4 ULog, ArduPilot DataFlash,
Betaflight blackbox and CSVs) return NumPy arrays; ``identify``, ``frf``, ``step``, ``margins``,
``simulate``, ``validate`` and ``preprocess`` run the very code of the ``crossid`` program in this
process (the same options, the same verdicts, the same numbers to the last digit) on log files or
on datasets already in memory; errors are exceptions carrying the program's one-line message.
See docs/python.md for the tutorial.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings as _warnings
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _crossid
from ._crossid import Dataset, Error

__all__ = [
    "Dataset", "Error", "UsageError", "VerdictError", "read_log", "read_ulog", "read_dataflash",
    "read_blackbox", "read_csv", "import_flight", "to_dataframe", "preprocess", "identify", "Result",
    "Parameter", "Model", "frf", "FrequencyResponse", "step", "margins", "simulate", "validate",
    "VehicleFile", "run",
]


class UsageError(Error):
    """Options the command does not take or values out of range (the program's exit status 2)."""


class VerdictError(Error):
    """The work ran and its verdict is negative (exit status 3): e.g. a step response the data do not
    support. A fit that is not usable is not raised: identify returns it with ``usable`` False."""


# ---- readers -----------------------------------------------------------------------------------


def read_log(path: Union[str, os.PathLike], columns: Optional[Sequence[str]] = None,
             skip_bad_lines: bool = False) -> Dataset:
    """Reads a crossid text log. ``columns``: only these channels (and t) are parsed. The read's
    warnings (a cut-off last line, skipped lines) are issued as Python warnings."""
    d, warns = _crossid._read_log(os.fspath(path), list(columns or []), bool(skip_bad_lines))
    for w in warns:
        _warnings.warn(w, stacklevel=2)
    return d


@dataclass
class ULog:
    """A PX4 ULog: ``topics[name]`` (``name_N`` for multi-instance N > 0) maps each field to its
    samples (float64; ``timestamp`` in microseconds)."""
    topics: Dict[str, Dict[str, np.ndarray]]
    parameters: Dict[str, float]
    info: Dict[str, str]
    messages: List[Tuple[int, int, str]]
    warnings: List[str]
    start_timestamp: int
    dropouts: int


def read_ulog(path: Union[str, os.PathLike]) -> ULog:
    """Reads a PX4 ULog (as pyulog reads it: the same topics, fields and values)."""
    return ULog(**_crossid._read_ulog(os.fspath(path)))


@dataclass
class DataFlash:
    """An ArduPilot DataFlash log: ``types[NAME][column]`` as pymavlink's DFReader gives the values
    (numbers as float64 arrays, text fields as lists of str); ``parameters`` the PARM messages."""
    types: Dict[str, Dict[str, Any]]
    parameters: List[Tuple[str, float]]
    warnings: List[str]


def read_dataflash(path: Union[str, os.PathLike], types: Optional[Sequence[str]] = None) -> DataFlash:
    """Reads an ArduPilot ``.bin`` log; ``types`` keeps only those message types (and PARM)."""
    return DataFlash(**_crossid._read_dataflash(os.fspath(path), list(types or [])))


@dataclass
class Blackbox:
    """One log of a Betaflight blackbox file: the main frames' fields in the decoder's raw units."""
    fields: Dict[str, np.ndarray]
    headers: Dict[str, str]
    warnings: List[str]
    logs: int


def read_blackbox(path: Union[str, os.PathLike], log: int = 1) -> Blackbox:
    """Decodes log ``log`` (1-based, as ``crossid info FILE.bbl`` lists them) of a ``.bbl``/``.BFL``."""
    return Blackbox(**_crossid._read_blackbox(os.fspath(path), int(log)))


def read_csv(path: Union[str, os.PathLike]) -> Dict[str, np.ndarray]:
    """A CSV with a header line (thrust stands, ulog2csv, blackbox_decode; ``.csv.gz`` inflated as it
    is parsed): each column as a float64 array (text cells are NaN)."""
    return _crossid._read_csv(os.fspath(path))


def import_flight(*files: Union[str, os.PathLike], rate: Optional[float] = None,
                  instance: Optional[Mapping[str, int]] = None, systemid: Optional[int] = None,
                  log: Optional[int] = None, profile: str = "auto") -> Dataset:
    """A PX4, Betaflight or ArduPilot flight on one time base with crossid's channel names: what
    ``crossid import FILE... -o LOG`` writes (docs/import.md)."""
    if not files:
        raise UsageError("give the file(s) to import")
    if rate is not None and not (float(rate) > 0):
        raise UsageError("rate must be a positive number of Hz")
    if profile not in ("auto", "px4", "betaflight"):
        raise UsageError("profile must be auto, px4 or betaflight")
    return _crossid._import_flight([os.fspath(f) for f in files], float(rate or 0), dict(instance or {}),
                                   int(systemid or 0), int(log or 0), profile)


def to_dataframe(d: Dataset):
    """The dataset as a pandas DataFrame indexed by t; ``df.attrs["units"]`` and ``["metadata"]``."""
    import pandas as pd
    df = pd.DataFrame({name: d[name] for name in d.channels}, index=pd.Index(d.t, name="t"))
    df.attrs["units"] = d.units
    df.attrs["metadata"] = d.metadata
    df.attrs["source"] = d.source
    return df


def _to_numpy(d: Dataset) -> np.ndarray:
    """t and every channel as the columns of one 2-D array (a copy)."""
    return np.column_stack([d.t] + [d[n] for n in d.channels])


Dataset.to_dataframe = to_dataframe
Dataset.to_numpy = _to_numpy


# ---- the program's commands, in this process ---------------------------------------------------

LogLike = Union[str, os.PathLike, Dataset]


def _option(name: str, value: Any) -> List[str]:
    flag = "--" + name.replace("_", "-")
    if value is None or value is False:
        return []
    if value is True:
        return [flag]
    if isinstance(value, tuple) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value):
        return [flag, f"{value[0]!r}:{value[1]!r}"]
    if isinstance(value, (list, tuple)):
        return [a for v in value for a in (flag, _text(v))]
    return [flag, _text(value)]


def _text(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return os.fspath(v) if isinstance(v, os.PathLike) else str(v)


def _logs(logs: Iterable[LogLike]) -> Tuple[List[str], Dict[str, Dataset]]:
    """Paths for the command line, and the datasets in memory under their names."""
    names, memory = [], {}
    for k, log in enumerate(logs):
        if isinstance(log, Dataset):
            name = log.source if log.source and log.source not in memory else f"<memory {k}>"
            memory[name] = log
            names.append(name)
        else:
            names.append(os.fspath(log))
    return names, memory


def _raise_for(status: int, command: str, err: str):
    lines = [l for l in err.splitlines() if l.strip()]
    last = lines[-1] if lines else f"crossid {command}: exit status {status}"
    prefix = f"crossid {command}: "
    message = last[len(prefix):] if last.startswith(prefix) else last
    if status == 2:
        raise UsageError(message)
    if status == 3:
        raise VerdictError(message)
    raise Error(message)


def _warn(err: str, command: str):
    for line in err.splitlines():
        marker = f"crossid {command}: warning: "
        if line.startswith(marker):
            _warnings.warn(line[len(marker):], stacklevel=3)


def _call(words: List[str], args: List[str], memory: Mapping[str, Dataset]) -> Tuple[int, str, str]:
    """The command run in-process: its exit status and its stdout and stderr as text."""
    status, out, err = _crossid._run(words, args, dict(memory))
    return status, out.decode("utf-8", "replace"), err.decode("utf-8", "replace")


def run(command: Union[str, Sequence[str]], *args: str, logs: Optional[Mapping[str, Dataset]] = None,
        check: bool = True) -> Tuple[int, str, str]:
    """Runs ``crossid COMMAND ARGS...`` in this process: (exit status, stdout, stderr). ``logs``:
    datasets in memory that the command reads under these names as it would read log files. With
    ``check``, a failure raises Error / UsageError / VerdictError with the program's one line."""
    words = command.split() if isinstance(command, str) else list(command)
    status, out, err = _call(words, [os.fspath(a) for a in args], logs or {})
    if check and status != 0:
        _raise_for(status, " ".join(words), err)
    return status, out, err


def _run_json(words: List[str], args: List[str], memory: Dict[str, Dataset],
              verdict_is_result: bool = False) -> Tuple[int, Dict[str, Any]]:
    status, out, err = _call(words, args + ["--json"], memory)
    command = " ".join(words)
    if status != 0 and not (verdict_is_result and status == 3 and out.strip()):
        _raise_for(status, command, err)
    _warn(err, command)
    return status, json.loads(out.strip().splitlines()[-1])


class _JsonFields:
    """The program's JSON fields as attributes (``result.usable`` is ``result.json["usable"]``)."""

    def __getattr__(self, name: str):
        try:
            return self.__dict__["json"][name]
        except KeyError:
            raise AttributeError(name) from None


@dataclass(frozen=True)
class Parameter:
    """An estimate: its value, its standard deviation corrected for coloured residuals (``std``, what
    the program prints), the classical white-residual one (``std_white``)."""
    value: float
    std: float
    std_corrected: float
    std_white: float

    def __float__(self) -> float:
        return self.value


class Model:
    """An identified model (lib/model): its frequency response and its response from rest."""

    def __init__(self, name: str, parameters: Mapping[str, float], structure: str = ""):
        self.name, self.structure = name, structure
        self.parameters = {k: float(v) for k, v in parameters.items()}

    def frequency_response(self, f_hz: Union[float, Sequence[float], np.ndarray]) -> np.ndarray:
        """H(j 2 pi f) from the model's own state-space matrices, its delay included."""
        w = 2 * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))
        return _crossid._frequency_response(self.name, self.structure, self.parameters, w)

    def bode(self, f_hz) -> Tuple[np.ndarray, np.ndarray]:
        """(gain in dB, phase in degrees, unwrapped) at ``f_hz``."""
        h = self.frequency_response(f_hz)
        return 20 * np.log10(np.abs(h)), np.degrees(np.unwrap(np.angle(h)))

    def simulate(self, u: Union[Sequence[float], np.ndarray], dt: float, zero_order_hold: bool = False) -> np.ndarray:
        """The output from rest (every state zero, the input zero before t = 0) to input samples
        ``u`` every ``dt`` s, the input linear between samples (or held)."""
        return _crossid._simulate_model(self.name, self.structure, self.parameters, np.asarray(u, dtype=float),
                                        float(dt), bool(zero_order_hold))

    def __repr__(self) -> str:
        p = ", ".join(f"{k}={v:.6g}" for k, v in self.parameters.items())
        return f"<crossid.Model {self.structure or self.name}: {p}>"


@dataclass
class Result(_JsonFields):
    """What ``crossid identify MODEL --json`` reports (docs/identification.md): the parameters with
    their uncertainties, the verdict (``usable``, ``reasons``, ``decided_by``), the fit, the residual
    analysis, and the model (``model``: simulate it, take its frequency response)."""
    json: Dict[str, Any]
    structure: str = ""
    parameters: Dict[str, Parameter] = field(init=False)

    def __post_init__(self):
        self.parameters = {
            k: Parameter(float(v["value"]), _num(v.get("std")), _num(v.get("std_corrected")), _num(v.get("std_white")))
            for k, v in self.json.get("parameters", {}).items()
        }

    @property
    def model(self) -> Model:
        return Model(str(self.json.get("model", "")), {k: p.value for k, p in self.parameters.items()}, self.structure)

    def __repr__(self) -> str:
        p = ", ".join(f"{k}={v.value:.6g}±{v.std:.2g}" for k, v in self.parameters.items())
        verdict = "usable" if self.json.get("usable") else "not usable"
        return f"<crossid.Result {self.json.get('model')}: {p}; fit {self.json.get('fit', float('nan')):.2f} %, {verdict}>"


def _num(v) -> float:
    return float("nan") if v is None else float(v)


# The identify models that write without a --dry-run of their own (the ground ones): a run that must
# not write gets a temporary copy of the vehicle file.
_NO_DRY_RUN = {"trim", "static"}


def _vehicle_args(model: str, vehicle, dry_run: bool) -> Tuple[List[str], Optional[tempfile.TemporaryDirectory]]:
    if vehicle is not None and not dry_run:
        return ["-p", os.fspath(vehicle)], None
    if vehicle is not None and model not in _NO_DRY_RUN:
        return ["-p", os.fspath(vehicle), "--dry-run"], None
    tmp = tempfile.TemporaryDirectory(prefix="crossid-")
    copy = os.path.join(tmp.name, "vehicle.yaml")
    if vehicle is not None and os.path.exists(vehicle):
        shutil.copy(vehicle, copy)
    return ["-p", copy] + ([] if model in _NO_DRY_RUN else ["--dry-run"]), tmp


def identify(model: str, *logs: LogLike, vehicle: Union[str, os.PathLike, None] = None, dry_run: bool = False,
             **options: Any) -> Result:
    """``crossid identify MODEL LOG... -p VEHICLE [options]``: ``model`` is trim, thrust, yaw, gyro,
    process or static; options are the command's, as keywords (``mode="hover", axis="roll",
    delay=True, range=(10, 40)``; ``--tie-poles`` is ``tie_poles=True``). Logs are paths or
    Datasets (read in memory). The vehicle file is written as the program writes it unless
    ``dry_run`` (without ``vehicle`` a temporary one is used, not written). A fit that is not
    usable is returned (``usable`` False, with its reasons), not raised."""
    names, memory = _logs(logs)
    vargs, tmp = _vehicle_args(model, vehicle, dry_run)
    try:
        args = names + vargs + [a for k, v in options.items() for a in _option(k, v)]
        _, j = _run_json(["identify", model], args, memory, verdict_is_result=True)
    finally:
        if tmp:
            tmp.cleanup()
    return Result(j, structure=str(options.get("structure", "")) if model == "process" else "")


@dataclass
class FrequencyResponse(_JsonFields):
    """``crossid frf --json``: frequencies (Hz), the response H (complex), coherence and the random
    error, and everything else the program reports (``json``)."""
    json: Dict[str, Any]

    def _series(self, key: str) -> np.ndarray:
        return np.array([_num(v) for v in self.json[key]])

    @property
    def f_hz(self) -> np.ndarray:
        return self._series("frequency_hz")

    @property
    def gain_db(self) -> np.ndarray:
        return self._series("magnitude_db")

    @property
    def phase_deg(self) -> np.ndarray:
        return self._series("phase_deg")

    @property
    def h(self) -> np.ndarray:
        """The complex response, from the gain and phase the program reports."""
        return 10 ** (self.gain_db / 20) * np.exp(1j * np.radians(self.phase_deg))

    @property
    def coherence(self) -> np.ndarray:
        return self._series("coherence")

    @property
    def excited(self) -> np.ndarray:
        return np.array(self.json["excited"], dtype=bool)


def frf(*logs: LogLike, input: str, output: str, **options: Any) -> FrequencyResponse:
    """``crossid frf LOG... --input CH --output CH [options]``: the frequency response with its
    coherence and random error."""
    names, memory = _logs(logs)
    args = names + ["--input", input, "--output", output] + [a for k, v in options.items() for a in _option(k, v)]
    return FrequencyResponse(_run_json(["frf"], args, memory)[1])


def step(log: LogLike, input: str, output: str, **options: Any) -> Dict[str, Any]:
    """``crossid step LOG --input CH --output CH [options] --json``: the loop's step response
    (raises VerdictError when the data do not support one)."""
    names, memory = _logs([log])
    args = names + ["--input", input, "--output", output] + [a for k, v in options.items() for a in _option(k, v)]
    return _run_json(["step"], args, memory)[1]


def margins(*logs: LogLike, vehicle: Union[str, os.PathLike, None] = None, **options: Any) -> Dict[str, Any]:
    """``crossid margins [LOG...] [-p VEHICLE] [options] --json``: gain and phase margins, crossover,
    of a vehicle file's loop or of a flight's."""
    names, memory = _logs(logs)
    args = names + (["-p", os.fspath(vehicle)] if vehicle is not None else [])
    args += [a for k, v in options.items() for a in _option(k, v)]
    return _run_json(["margins"], args, memory)[1]


def validate(vehicle: Union[str, os.PathLike], *logs: LogLike, **options: Any) -> Dict[str, Any]:
    """``crossid validate -p VEHICLE LOG... [options] --json``; a model falling short is reported in
    the result (its exit status 3 is not raised)."""
    names, memory = _logs(logs)
    args = ["-p", os.fspath(vehicle)] + names + [a for k, v in options.items() for a in _option(k, v)]
    return _run_json(["validate"], args, memory, verdict_is_result=True)[1]


def _to_dataset(words: List[str], args: List[str], memory: Dict[str, Dataset]) -> Dataset:
    with tempfile.TemporaryDirectory(prefix="crossid-") as tmp:
        out = os.path.join(tmp, "out.log")
        status, _, err = _call(words, args + ["-o", out], memory)
        if status != 0:
            _raise_for(status, " ".join(words), err)
        _warn(err, " ".join(words))
        d, _ = _crossid._read_log(out, [], False)
    return d


def simulate(vehicle: Union[str, os.PathLike], **options: Any) -> Dataset:
    """``crossid simulate -p VEHICLE --scenario NAME [options]``: the flight core's flight, as a
    Dataset (``scenario="chirp-roll", duration=30, seed=1``)."""
    args = ["-p", os.fspath(vehicle)] + [a for k, v in options.items() for a in _option(k, v)]
    return _to_dataset(["simulate"], args, {})


def preprocess(log: LogLike, **options: Any) -> Dataset:
    """``crossid preprocess LOG [options]``: cut (``range=(t0, t1)``), low-pass (``lowpass=HZ``,
    zero phase), resample, detrend; the result as a Dataset."""
    names, memory = _logs([log])
    return _to_dataset(["preprocess"], names + [a for k, v in options.items() for a in _option(k, v)], memory)


class VehicleFile:
    """A vehicle file (docs/params-format.md) as nested dicts: ``load`` checks it as every command
    does; ``save`` writes it atomically, only when it is a valid vehicle file."""

    def __init__(self, data: Optional[Dict[str, Any]] = None, path: Optional[str] = None):
        self.data = data if data is not None else {"format": "crossid-params/1"}
        self.path = path

    @classmethod
    def load(cls, path: Union[str, os.PathLike]) -> "VehicleFile":
        return cls(_crossid._load_vehicle(os.fspath(path)), os.fspath(path))

    def save(self, path: Union[str, os.PathLike, None] = None) -> None:
        target = os.fspath(path) if path is not None else self.path
        if target is None:
            raise UsageError("give the path to write")
        _crossid._save_vehicle(self.data, target)
        self.path = target

    def __getitem__(self, dotted: str) -> Any:
        node: Any = self.data
        for k in dotted.split("."):
            node = node[k]
        return node

    def __repr__(self) -> str:
        return f"<crossid.VehicleFile {self.path}: {', '.join(self.data)}>"
