"""Parameters declared once: a dataclass field carries its default, unit, help text and check.

    time_limit: float = field(default=30.0, metadata=param(unit="s", help="search budget", check=positive))

From such fields the `aerial-cap` options (commands/options.py), the nodes' ROS parameter declarations
(ros/node_runtime.py) and the validation are generated; `check_fields` in a dataclass's `__post_init__` applies
the same checks to values given in code. An interface may name a field differently (`--shortcut` for
ShortcutConfig.attempts, `shortcut_attempts` on the planner node): `declared(..., rename=...)`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable

_KEY = "aerial_cap_parameter"


class ParameterError(ValueError):
    """A value of the wrong type or outside the range its parameter declares."""


@dataclass(frozen=True)
class Check:
    """A condition on a parameter value, and how the messages and the manual state it (e.g. "> 0")."""

    holds: Callable[[Any], bool]
    text: str
    choices: tuple[str, ...] | None = None     # the command line offers them as argparse choices


positive = Check(lambda v: v > 0, "> 0")
non_negative = Check(lambda v: v >= 0, ">= 0")


def at_least(bound: float) -> Check:
    return Check(lambda v: v >= bound, f">= {bound:g}")


def within(low: float, high: float) -> Check:
    return Check(lambda v: low <= v <= high, f"within [{low:g}, {high:g}]")


def one_of(*choices: str) -> Check:
    return Check(lambda v: v in choices, f"one of {', '.join(choices)}", choices)


@dataclass(frozen=True)
class _Spec:
    help: str
    unit: str
    check: Check | None


def param(*, help: str, unit: str = "", check: Check | None = None) -> dict:
    """The `metadata` of a dataclass field that is a parameter."""
    return {_KEY: _Spec(help, unit, check)}


@dataclass(frozen=True)
class Parameter:
    """One declared parameter as an interface sees it: its name there, default, unit, help and check."""

    name: str            # in this interface (ROS parameter name, command-line option dest)
    field: str           # the dataclass field it sets
    default: Any
    unit: str
    help: str
    check: Check | None
    owner: type | None = None     # the dataclass that declares it

    @property
    def choices(self) -> tuple[str, ...] | None:
        return self.check.choices if self.check else None

    def description(self) -> str:
        """Help text with the unit and the check, e.g. "search budget [s] (> 0)"."""
        unit = f" [{self.unit}]" if self.unit else ""
        check = f" ({self.check.text})" if self.check else ""
        return f"{self.help}{unit}{check}"

    def convert(self, value):
        """The value in the parameter's type, checked; ParameterError with the reason otherwise.

        A float parameter accepts integers (`-p rate:=500`, `--time-limit 5`); an integer parameter accepts
        floats of integral value; a list of floats keeps the default's length."""
        default = self.default
        try:
            if isinstance(default, bool):
                if not isinstance(value, bool):
                    raise TypeError("true or false")
            elif isinstance(default, int):
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
                    raise TypeError("an integer")
                value = int(value)
            elif isinstance(default, float):
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                    raise TypeError("a number")
                value = float(value)
            elif isinstance(default, str):
                if not isinstance(value, str):
                    raise TypeError("a string")
            elif isinstance(default, (tuple, list)):
                if isinstance(value, (str, bytes)) or not all(
                        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value):
                    raise TypeError("a list of numbers")
                if len(value) != len(default):
                    raise TypeError(f"a list of {len(default)} numbers")
                value = type(default)(float(x) for x in value)
        except TypeError as exc:
            raise ParameterError(f"{self.name} must be {exc}, got {value!r}") from None
        if self.check is not None and not self.check.holds(value):
            raise ParameterError(f"{self.name} must be {self.check.text}, got {value!r}")
        return value

    def problem(self, value) -> str | None:
        """Why `value` is not acceptable, or None."""
        try:
            self.convert(value)
        except ParameterError as exc:
            return str(exc)
        return None


def declared(cls, *fields: str, rename: dict[str, str] | None = None) -> tuple[Parameter, ...]:
    """The parameters a dataclass declares (all of them, or the named fields in that order), each under its name
    in `rename` or its field name."""
    rename = rename or {}
    specs = {f.name: f for f in dataclasses.fields(cls) if _KEY in f.metadata}
    unknown = [name for name in (*fields, *rename) if name not in specs]
    if unknown:
        raise KeyError(f"{cls.__name__} declares no parameter {unknown[0]!r}")
    out = []
    for name in fields or tuple(specs):
        f = specs[name]
        spec = f.metadata[_KEY]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        out.append(Parameter(rename.get(name, name), name, default, spec.unit, spec.help, spec.check, cls))
    return tuple(out)


def check_fields(instance) -> None:
    """Raise ParameterError when a declared field of a dataclass instance fails its check (for __post_init__)."""
    for p in declared(type(instance)):
        p.convert(getattr(instance, p.field))


def values(parameters: tuple[Parameter, ...], source: Callable[[str], Any]) -> dict[str, Any]:
    """{field: checked value} of the parameters, reading each by its interface name from `source`."""
    return {p.field: p.convert(source(p.name)) for p in parameters}
