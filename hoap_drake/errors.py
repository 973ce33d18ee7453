"""One exception hierarchy for the project.

Every message says what was wrong, where (file, field, joint, time) and what to do. The CLI
prints the message on one line and exits non-zero. `require_number` and `require_finite_fields`
are the configs' range checks.
"""

import dataclasses
import math
import numbers


class HoapDrakeError(Exception):
    """Base of every error the project raises on purpose."""


class ConfigError(HoapDrakeError):
    """A scenario or configuration file (or a value in one) is invalid."""


class OrderError(ConfigError):
    """An order (plain English, `hoap_drake.planning.orders`) that does not parse, or that the
    planner cannot carry out (`hoap_drake.planning.skills`); the message says why."""


class ModelError(HoapDrakeError):
    """A model, joint, posture or limit is invalid."""


class DataError(HoapDrakeError):
    """Input data (a recording, a trajectory array) is malformed."""


class SimulationError(HoapDrakeError):
    """A simulation could not be built or run."""


class Terminated(BaseException):
    """SIGTERM, raised in the main thread by the CLI's handler (the counterpart of Ctrl-C's
    KeyboardInterrupt): the command stops, its outputs are not written, exit status 143."""


def require_number(value, field: str, lo: float = -float("inf"), hi: float = float("inf"), *,
                   lo_open: bool = False, hi_open: bool = False, unit: str = "",
                   integer: bool = False, why: str = ""):
    """`value` if it is a finite number (an integer if `integer`) in [lo, hi] (open ends with
    `lo_open` / `hi_open`; an infinite bound is no bound); else ConfigError naming `field`,
    the value and what is allowed (`why`: a reason appended to the message). The one check of
    "a finite number in a range" for every config field."""
    kind = numbers.Integral if integer else numbers.Real
    ok = isinstance(value, kind) and not isinstance(value, bool)
    if ok:
        v = float(value)
        ok = (math.isfinite(v) and (v > lo if lo_open else v >= lo)
              and (v < hi if hi_open else v <= hi))
    if ok:
        return value
    unit_text = f" {unit}" if unit else ""

    def show(bound):
        return str(int(bound)) if float(bound).is_integer() else f"{bound:g}"

    if lo == -float("inf") and hi == float("inf"):
        allowed = "any finite"
    elif hi == float("inf"):
        allowed = f"{'>' if lo_open else '>='} {show(lo)}{unit_text}"
    elif lo == -float("inf"):
        allowed = f"{'<' if hi_open else '<='} {show(hi)}{unit_text}"
    else:
        allowed = (f"in {'(' if lo_open else '['}{show(lo)}, {show(hi)}{')' if hi_open else ']'}"
                   f"{unit_text}")
    noun = "an integer" if integer else "a finite number"
    allowed = f"must be {noun} {allowed}" if allowed != "any finite" else f"must be {noun}"
    raise ConfigError(f"{field} = {value!r}: {allowed}" + (f" ({why})" if why else ""))


def require_finite_fields(config, where: str) -> None:
    """ConfigError naming the first field of the dataclass `config` (recursively: nested
    dataclasses, lists, dicts) that holds a NaN or an infinity."""
    def walk(value, field):
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            for f in dataclasses.fields(value):
                walk(getattr(value, f.name), f"{field}.{f.name}")
        elif isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{field}.{k}")
        elif isinstance(value, (list, tuple)):
            for k, v in enumerate(value):
                walk(v, f"{field}[{k}]")
        elif isinstance(value, numbers.Real) and not isinstance(value, bool) \
                and not math.isfinite(float(value)):
            raise ConfigError(f"{field} = {value!r}: must be a finite number")

    walk(config, where)
