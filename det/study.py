"""Study files (``studies/*.toml``): parse with tomllib, validate, resolve paths, write back.

Every error is a :class:`StudyError` naming the file, the line and the key, and saying what is
wrong; unknown keys are errors so a typo never passes silently. Relative paths resolve against
the study file's folder. Keys, types and defaults: docs/study_format.md.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import json
import math
import os
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from det.classify import Thresholds
from det.parameters import ParameterError, ParameterSampling, parse_parameters
from fault_catalog.errors import InputError
from fault_catalog.textfile import read_text


class StudyError(ValueError):
    """Bad study file; the CLI maps it to exit code 2."""

    def __init__(self, path: Path | str, line: int | None, key: str, what: str):
        self.path, self.line, self.key, self.what = Path(path), line, key, what
        where = f"{path}:{line}" if line else f"{path}"
        super().__init__(f"{where}: [{key}] {what}")


@dataclass(frozen=True)
class StudyInfo:
    name: str
    description: str = ""
    seed: int = 0  # random seed for sampled parameters (recorded in the manifest)


@dataclass(frozen=True)
class VehicleSpec:
    name: str
    design: dict[str, float] = field(default_factory=dict)  # [vehicle.design] overrides (vehicles.design)

    @property
    def variant(self) -> str:
        """The vehicle's name with its design overrides (vehicles.design.variant_name)."""
        from vehicles.design import variant_name

        return variant_name(self.name, self.design)


@dataclass(frozen=True)
class MissionSpec:
    name: str  # ndarc | ndarc:leg2 | hover:SECONDS
    wind: str | None = None  # wind spec as in `det simulate --wind`


@dataclass(frozen=True)
class FaultsSpec:
    catalog: str | None = "default"  # the vehicle's default catalog, unless fmeca is given
    fmeca: Path | None = None
    fta: tuple[Path, ...] = ()
    include: tuple[str, ...] = ()  # mode ids or label patterns (fnmatch); empty = all
    exclude: tuple[str, ...] = ()


@dataclass(frozen=True)
class BranchingSpec:
    intervals: int = 4  # intervals per phase
    phase_intervals: dict[str, int] = field(default_factory=dict)  # per-phase overrides
    max_depth: int = 2  # faults per path
    probability_cutoff: float = 1e-12  # absolute probability per flight below which not simulated
    onset_fraction: float = 0.5  # where in an interval the fault starts (0.5 = midpoint)
    max_branches: int = 200_000  # guard: branches planned per depth at most (with resolve_to: flown in all)
    refine: bool = False  # split the windows where the class changes (det.refine)
    refine_tolerance: float = 0.05  # stop when each class's bound <= this x its probability
    refine_max_splits: int = 4  # splits in three of one window at most
    refine_probe: bool = True  # with refine: split once the windows that could hide a worse class
    resolve_to: float | None = None  # fly best-first until unresolved mass per flight <= this (det.best_first)
    resolve_budget_s: float | None = None  # wall time [s] after which best-first stops (None: no limit)


@dataclass(frozen=True)
class RunSpec:
    out_dir: Path | None = None  # None: results/<study name> under the working directory
    batch_size: int = 1024  # branches per simulator call and per committed part
    devices: int = 1  # devices the runner spreads a batch over
    record_worst: int = 3  # trajectories kept of the N worst branches per class
    dt: float = 0.05  # vehicle integration step [s]
    slots: int | str = "auto"  # branches flown at once by the compiled program (a call's rows queue for
    #   them), or "auto": each call's own (det.pool_size; bench/README.md)
    max_branch_steps: int = 10_000_000_000  # planned work above which the study is refused (det.workload)


@dataclass(frozen=True)
class UncertaintySpec:
    rate_samples: int = 0  # lognormal rate samples re-weighting the flown tree (det.uncertainty); 0 = off
    parameters: ParameterSampling = ParameterSampling()  # sampled vehicle/day parameters (det.parameters)


@dataclass(frozen=True)
class DesignSpec:
    sweep: dict[str, tuple[float, ...]] = field(default_factory=dict)  # one parameter: its values (det.sweep)


@dataclass(frozen=True)
class Study:
    path: Path  # the study file (resolved)
    study: StudyInfo
    vehicle: VehicleSpec
    mission: MissionSpec
    faults: FaultsSpec = FaultsSpec()
    branching: BranchingSpec = BranchingSpec()
    outcomes: Thresholds = Thresholds()
    run: RunSpec = RunSpec()
    uncertainty: UncertaintySpec = UncertaintySpec()
    design: DesignSpec = DesignSpec()

    def error(self, key: str, what: str) -> StudyError:
        """A StudyError for ``key`` (dotted, e.g. ``branching.phase_intervals.cruise``)."""
        try:
            line = key_line(read_text(self.path), key)
        except InputError:
            line = None
        return StudyError(self.path, line, key, what)


# ---- conversion of one value: return the converted value or raise ValueError(what is wrong)


def _int(lo: int, hi: int | None = None) -> Callable[[Any], int]:
    def conv(v):
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"expected an integer, got {v!r}")
        if v < lo or (hi is not None and v > hi):
            raise ValueError(f"{v} is out of range [{lo}, {hi if hi is not None else 'inf'}]")
        return v

    return conv


def _slots(v) -> int | str:
    """``[run] slots``: "auto" or a count of at least 8."""
    if v == "auto":
        return v
    try:
        return _int(8, 1 << 16)(v)
    except ValueError as e:
        raise ValueError(f'{e} (or "auto")') from None


def _float(
    lo: float, hi: float, open_lo: bool = False, open_hi: bool = False
) -> Callable[[Any], float]:
    def conv(v):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
            raise ValueError(f"expected a number, got {v!r}")
        if v < lo or v > hi or (open_lo and v == lo) or (open_hi and v == hi):
            raise ValueError(
                f"{v} is out of range {'(' if open_lo else '['}{lo}, {hi}{')' if open_hi else ']'}"
            )
        return float(v)

    return conv


def _str(pattern: str | None = None, hint: str = "") -> Callable[[Any], str]:
    def conv(v):
        if not isinstance(v, str) or not v.strip():
            raise ValueError(f"expected a non-empty string, got {v!r}")
        if pattern and not re.fullmatch(pattern, v):
            raise ValueError(f"{v!r} is not valid{': ' + hint if hint else ''}")
        return v

    return conv


def _bool(v):
    if not isinstance(v, bool):
        raise ValueError(f"expected true or false, got {v!r}")
    return v


def _any_str(v):
    if not isinstance(v, str):
        raise ValueError(f"expected a string, got {v!r}")
    return v


def _str_list(v):
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
        raise ValueError(f"expected a list of non-empty strings, got {v!r}")
    return tuple(v)


def _deg(lo: float, hi: float) -> Callable[[Any], float]:
    return lambda v: math.radians(_float(lo, hi, open_lo=True)(v))


MIN_DT = 1e-3
"""[s] The smallest vehicle step a study may ask for. The fastest dynamics the models integrate
are the rotors' flapping lag, 16 / (gamma Omega) ~ 0.05 s (sim_jax.rotor), the drive faults'
torque transients (decay 0.05 s, oscillations at 10 Hz or less: sim_jax.electric_drive) and the
motor speed loops (a 2 % step rises in 0.08-0.18 s); the drives' current loops are discretised
exactly at any step. RK4 resolves all of them at 10 ms: a smaller step only multiplies the cost
(the two-leg mission at 1 ms is 3.7 million steps a branch)."""


def _step(v) -> float:
    dt = _float(0.0, 0.2, open_lo=True)(v)
    if dt < MIN_DT:
        raise ValueError(f"{dt:g} s is below {MIN_DT:g} s, the smallest step the models justify: their "
                         "fastest dynamics (flapping lag, fault transients, speed loops) take 0.05 s or "
                         "more, so a smaller step only multiplies the cost (docs/study_format.md)")
    return dt


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask, as a container or taskset sets it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity masks on this platform
        return os.cpu_count() or 1


def check_devices(v) -> int:
    """Host devices to fly on: an integer from 1 to this machine's usable CPUs (a host device is a
    core, DESIGN.md 10); ValueError otherwise. For ``[run] devices`` and ``det run --devices``."""
    n = _int(1)(v)
    if n > usable_cpus():
        raise ValueError(f"{n} devices, but this machine's {usable_cpus()} CPUs allow at most "
                         f"{usable_cpus()}: a host device is a core (DESIGN.md 10)")
    return n


_MISSION = r"ndarc|ndarc:leg2|hover:[0-9]+(\.[0-9]+)?"
_NAME = r"[A-Za-z0-9_.-]+"

# section -> {toml key: (dataclass field, converter)}; a path converter is marked "path".
_KEYS: dict[str, dict[str, tuple[str, Any]]] = {
    "study": {
        "name": ("name", _str(_NAME, "letters, digits, _ . -")),
        "description": ("description", _any_str),
        "seed": ("seed", _int(0)),
    },
    "vehicle": {"name": ("name", _str(_NAME, "letters, digits, _ . -")), "design": ("design", "numbers")},
    "mission": {
        "name": ("name", _str(_MISSION, "ndarc | ndarc:leg2 | hover:SECONDS")),
        "wind": ("wind", _str()),
    },
    "faults": {
        "catalog": ("catalog", _str("default", 'only "default" is available')),
        "fmeca": ("fmeca", "path"),
        "fta": ("fta", "paths"),
        "include": ("include", _str_list),
        "exclude": ("exclude", _str_list),
    },
    "branching": {
        "intervals": ("intervals", _int(1, 10_000)),
        "phase_intervals": ("phase_intervals", "table"),
        "max_depth": ("max_depth", _int(1, 8)),
        "probability_cutoff": ("probability_cutoff", _float(0.0, 1.0, open_hi=True)),
        "onset_fraction": ("onset_fraction", _float(0.0, 1.0, open_lo=True, open_hi=True)),
        "max_branches": ("max_branches", _int(1)),
        "refine": ("refine", _bool),
        "refine_tolerance": ("refine_tolerance", _float(0.0, 1.0, open_lo=True)),
        "refine_max_splits": ("refine_max_splits", _int(1, 30)),
        "refine_probe": ("refine_probe", _bool),
        "resolve_to": ("resolve_to", _float(0.0, 1.0, open_lo=True, open_hi=True)),
        "resolve_budget_s": ("resolve_budget_s", _float(0.0, 1e8, open_lo=True)),
    },
    "outcomes": {
        "rotor_speed_floor": ("rotor_speed_floor", _float(0.0, 1.5)),
        "crash_attitude_deg": ("crash_attitude", _deg(0.0, 180.0)),
        "crash_rate_deg_s": ("crash_rate", _deg(0.0, 3600.0)),
        "crash_touchdown_speed": ("crash_touchdown_speed", _float(0.0, 100.0, open_lo=True)),
        "impact_altitude_loss": ("impact_altitude_loss", _float(0.0, 1e5)),
        "critical_attitude_deg": ("critical_attitude", _deg(0.0, 180.0)),
        "critical_rate_deg_s": ("critical_rate", _deg(0.0, 3600.0)),
        "critical_altitude_loss": ("critical_altitude_loss", _float(0.0, 1e5)),
        "critical_rotor_speed_ratio": ("critical_rotor_speed_ratio", _float(0.0, 1.5)),
        "gear_touchdown_speed": ("gear_touchdown_speed", _float(0.0, 100.0, open_lo=True)),
        "crash_touchdown_ground_speed": ("crash_touchdown_ground_speed", _float(0.0, 200.0, open_lo=True)),
        "gear_touchdown_ground_speed": ("gear_touchdown_ground_speed", _float(0.0, 200.0, open_lo=True)),
        "reserve_min": ("reserve_min", _float(0.0, 1.0)),
        "irp_time_max": ("irp_time_max", _float(0.0, 1e6)),
        "motor_temp_warning": ("motor_temp_warning", _float(0.0, 1e4, open_lo=True)),
        "dest_distance_max": ("dest_distance_max", _float(0.0, 1e7)),
    },
    "run": {
        "out_dir": ("out_dir", "path"),
        "batch_size": ("batch_size", _int(1, 1 << 20)),
        "devices": ("devices", check_devices),
        "record_worst": ("record_worst", _int(0, 1000)),
        "dt": ("dt", _step),
        "slots": ("slots", _slots),
        "max_branch_steps": ("max_branch_steps", _int(1)),
    },
    "uncertainty": {
        "rate_samples": ("rate_samples", _int(0, 1_000_000)),
        "parameters": ("parameters", "parameters"),
    },
    "design": {"sweep": ("sweep", "sweep")},
}
_CLASSES = {
    "study": StudyInfo,
    "vehicle": VehicleSpec,
    "mission": MissionSpec,
    "faults": FaultsSpec,
    "branching": BranchingSpec,
    "outcomes": Thresholds,
    "run": RunSpec,
    "uncertainty": UncertaintySpec,
    "design": DesignSpec,
}
_REQUIRED = ("study", "vehicle", "mission")


def key_line(text: str, key: str) -> int | None:
    """1-based line of dotted ``key`` (``section``, ``section.key``, ``section.table.key``) in
    TOML ``text``; the line of the closest enclosing table if the key itself is not written."""
    current, header = "", None
    for i, raw in enumerate(text.splitlines(), 1):
        s = raw.split("#", 1)[0].strip()
        m = re.fullmatch(r"\[\s*([A-Za-z0-9_.-]+)\s*\]", s)
        if m:
            current = m[1]
            header = header or (i if current == key else None)
            continue
        km = re.match(r"([A-Za-z0-9_-]+)\s*=", s)
        if km:
            full = f"{current}.{km[1]}" if current else km[1]
            if full == key or key.startswith(full + "."):
                return i
    if header is None and "." in key:
        return key_line(text, key.rsplit(".", 1)[0])
    return header


def _line_key(text: str, line: int | None) -> str:
    """Dotted key written on 1-based ``line`` (its table if no key is there; "toml" if unknown)."""
    if line is None:
        return "toml"
    current = ""
    for i, raw in enumerate(text.splitlines()[:line], 1):
        s = raw.split("#", 1)[0].strip()
        if m := re.fullmatch(r"\[\s*([A-Za-z0-9_.-]+)\s*\]", s):
            current = m[1]
        elif i == line and (km := re.match(r"([A-Za-z0-9_-]+)\s*=", s)):
            return f"{current}.{km[1]}" if current else km[1]
    return current or "toml"


def _resolve_path(v, base: Path) -> Path:
    if not isinstance(v, str) or not v:
        raise ValueError(f"expected a path string, got {v!r}")
    return (base / v).resolve()


def _int_table(key: str, value: Any, err) -> dict[str, int]:
    """A table of name = positive integer (e.g. intervals per phase)."""
    if not isinstance(value, dict):
        raise err(key, "expected a table of phase = intervals")
    out = {}
    for k, n in value.items():
        try:
            out[k] = _int(1, 10_000)(n)
        except ValueError as e:
            raise err(f"{key}.{k}", str(e)) from None
    return out


def _float_table(key: str, value: Any, err) -> dict[str, float]:
    """A table of name = finite number (design overrides)."""
    if not isinstance(value, dict):
        raise err(key, "expected a table of parameter = number")
    out = {}
    for k, x in value.items():
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise err(f"{key}.{k}", f"expected a finite number, got {x!r}")
        out[k] = float(x)
    return out


def _sweep(key: str, value: Any, err) -> dict[str, tuple[float, ...]]:
    """One design parameter = a list of at least two distinct finite numbers."""
    if not isinstance(value, dict) or len(value) != 1:
        raise err(key, "expected one parameter = [values], e.g. { battery_energy_kwh = [400, 552, 700] }")
    (name, xs), = value.items()
    if not isinstance(xs, list) or len(xs) < 2:
        raise err(f"{key}.{name}", "expected a list of at least two values")
    vals = _float_table(f"{key}.{name}", dict(enumerate(xs)), err).values()
    if len(set(vals)) != len(xs):
        raise err(f"{key}.{name}", "values must be distinct")
    return {name: tuple(vals)}


def _parameters(key: str, value: Any, err) -> ParameterSampling:
    try:
        return parse_parameters(value, _int(0))
    except ParameterError as e:
        raise err(f"{key}.{e.key}" if e.key else key, e.what) from None


def _section(name: str, table: Any, path: Path, text: str) -> Any:
    err = lambda key, what: StudyError(path, key_line(text, key), key, what)
    if not isinstance(table, dict):
        raise err(name, "expected a table")
    spec, kwargs = _KEYS[name], {}
    for key, value in table.items():
        if key not in spec:
            raise err(f"{name}.{key}", f"unknown key (known: {', '.join(spec)})")
        attr, conv = spec[key]
        try:
            if conv == "path":
                kwargs[attr] = _resolve_path(value, path.parent)
            elif conv == "paths":
                kwargs[attr] = tuple(_resolve_path(p, path.parent) for p in _str_list(value))
            elif conv == "table":
                kwargs[attr] = _int_table(f"{name}.{key}", value, err)
            elif conv == "numbers":
                kwargs[attr] = _float_table(f"{name}.{key}", value, err)
            elif conv == "sweep":
                kwargs[attr] = _sweep(f"{name}.{key}", value, err)
            elif conv == "parameters":
                kwargs[attr] = _parameters(f"{name}.{key}", value, err)
            else:
                kwargs[attr] = conv(value)
        except StudyError:
            raise
        except ValueError as e:
            raise err(f"{name}.{key}", str(e)) from None
    missing = [
        f.name
        for f in dataclasses.fields(_CLASSES[name])
        if f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
        and f.name not in kwargs
    ]
    if missing:
        raise err(name, f"missing required key {missing[0]!r}")
    return _CLASSES[name](**kwargs)


def _check(study: Study, text: str) -> Study:
    f, p = study.faults, study.path
    err = lambda key, what: StudyError(p, key_line(text, key), key, what)
    if f.fmeca is not None:
        study = dataclasses.replace(study, faults=dataclasses.replace(f, catalog=None))
    for key, paths in (("faults.fmeca", [f.fmeca] if f.fmeca else []), ("faults.fta", f.fta)):
        for q in paths:
            try:  # opened and decoded as its reader will: a bad file stops here, not after set-up
                read_text(q)
            except InputError as e:
                raise err(key, f"{q}{f':{e.line}' if e.line else ''}: {e.message}") from None
    u = study.uncertainty
    if u.parameters.samples and u.parameters.seed is None:
        ps = dataclasses.replace(u.parameters, seed=study.study.seed)
        study = dataclasses.replace(study, uncertainty=dataclasses.replace(u, parameters=ps))
    th = study.outcomes
    if th.critical_rotor_speed_ratio < th.rotor_speed_floor:
        raise err("outcomes.critical_rotor_speed_ratio", "must not be below rotor_speed_floor")
    if th.critical_attitude > th.crash_attitude:
        raise err("outcomes.critical_attitude_deg", "must not exceed crash_attitude_deg")
    if th.critical_rate > th.crash_rate:
        raise err("outcomes.critical_rate_deg_s", "must not exceed crash_rate_deg_s")
    if th.gear_touchdown_speed > th.crash_touchdown_speed:
        raise err("outcomes.gear_touchdown_speed", "must not exceed crash_touchdown_speed")
    if th.gear_touchdown_ground_speed > th.crash_touchdown_ground_speed:
        raise err("outcomes.gear_touchdown_ground_speed", "must not exceed crash_touchdown_ground_speed")
    return study


def parse_study(text: str, path: Path | str) -> Study:
    """Study from TOML ``text`` read from ``path`` (used for messages and relative paths)."""
    path = Path(path).resolve()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:  # Python 3.11 gives the position only in the message
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(e))
        line = int(m[1]) if m else None
        what = re.sub(r"\s*\(at line.*\)$", "", str(e))
        raise StudyError(
            path,
            line,
            _line_key(text, line),
            f"not valid TOML: {what}" + (f" (column {m[2]})" if m else ""),
        ) from None
    for name in data:
        if name not in _KEYS:
            raise StudyError(
                path, key_line(text, name), name, f"unknown section (known: {', '.join(_KEYS)})"
            )
    for name in _REQUIRED:
        if name not in data:
            raise StudyError(path, None, name, "missing required section")
    sections = {name: _section(name, data[name], path, text) for name in data}
    return _check(Study(path=path, **sections), text)


def load_study(path: Path | str) -> Study:
    """Read, parse and validate a study file."""
    path = Path(path)
    try:
        text = read_text(path)
    except InputError as e:
        raise StudyError(path, e.line or None, "file", e.message) from None
    return parse_study(text, path)


def select_modes(modes: list, spec: FaultsSpec) -> list:
    """Catalog modes kept by ``include`` / ``exclude`` (mode id or ``slot.effect`` label, fnmatch;
    ``battery.effect`` is that effect on any pack, as a catalog's ``battery`` row is)."""

    def hit(m, pats):
        names = (m.mode_id, m.label, re.sub(r"^battery\d+\.", "battery.", m.label))
        return any(fnmatch.fnmatchcase(n, p) for n in names for p in pats)

    return [
        m for m in modes if (not spec.include or hit(m, spec.include)) and not hit(m, spec.exclude)
    ]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, (str, Path)):
        return json.dumps(str(v))  # a JSON string is a valid TOML basic string
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def dump_study(study: Study) -> str:
    """The resolved study (every key, defaults filled, absolute paths) as TOML text."""
    out: list[str] = [f"# resolved from {study.path}"]
    for name, spec in _KEYS.items():
        obj, tables = getattr(study, name), []
        if name == "design" and not obj.sweep:  # a study without a sweep reads as before sweeps
            continue
        out.append(f"\n[{name}]")
        for key, (attr, _) in spec.items():
            v = getattr(obj, attr)
            if v is None:
                continue
            if isinstance(v, ParameterSampling):
                if v.samples:
                    tables.append((key, v))
                continue
            if isinstance(v, dict):
                if v or (name, key) != ("vehicle", "design"):  # no overrides: as before variants
                    tables.append((key, v))
                continue
            out.append(f"{key} = {_toml_value(math.degrees(v) if key.endswith(('_deg', '_deg_s')) else v)}")
        for key, table in tables:
            out.append(f"\n[{name}.{key}]")
            if isinstance(table, ParameterSampling):
                out.extend(table.toml_lines())
                continue
            out.extend(f"{k} = {_toml_value(x)}" for k, x in sorted(table.items()))
    return "\n".join(out) + "\n"
