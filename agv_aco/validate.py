"""One validation layer: the rules every entry point checks its inputs with, and the words of its errors.

A :class:`Rule` checks a Python value (``check``, strict: ``True`` is no integer, ``"false"`` no
bool) and parses command-line text (``parse``: ``true/false/yes/no/1/0`` for a bool, ``none`` for
an optional value). Each error is a ``ValueError`` that names the option and what it accepts.
Config dataclasses declare a rule per field with :func:`option`; :func:`check_fields` applies them
in ``__post_init__``, :func:`parse_fields` turns ``KEY=VALUE`` text into typed values and
:func:`replace_fields` changes fields by name, refusing unknown ones. Cells, seeds and file paths
have their own checks below, so the API, the CLI and the simulator refuse the same inputs alike.
"""

from __future__ import annotations

import dataclasses
import math
import os
import stat
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

TRUE_WORDS = ("true", "yes", "1")
FALSE_WORDS = ("false", "no", "0")
NONE_WORDS = ("none", "null")
#: map and scenario files larger than this are refused before reading (override per call)
MAX_INPUT_BYTES = 64 * 1024 * 1024


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _finite(v: Any) -> bool:
    """A real number that converts to a finite float (an int above 1e308 does not: no OverflowError)."""
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _is_pair(value: Any) -> bool:
    """A sequence or 1-D array of length 2 (a string, a dict or a 0-d array is none)."""
    if isinstance(value, np.ndarray):
        return value.ndim == 1 and len(value) == 2
    return not isinstance(value, (str, bytes, Mapping)) and isinstance(value, Sequence) and len(value) == 2


def show(value: Any, limit: int = 80) -> str:
    """``repr(value)`` for an error message, shortened (a 5000-digit int's repr itself raises ValueError)."""
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - a message must never fail
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


class Rule:
    """What one option accepts: ``check`` a Python value, ``parse`` command-line text; ``text`` says it in words."""

    text = "a value"

    def check(self, name: str, value: Any) -> Any:
        return value

    def parse(self, name: str, text: str) -> Any:
        return self.check(name, text.strip())

    def fail(self, name: str, value: Any) -> ValueError:
        return ValueError(f"option {name} must be {self.text}, got {show(value)}")


class Bool(Rule):
    """A Python bool (numpy's too); on the command line true/false/yes/no/1/0, any case."""

    text = "True or False"

    def check(self, name: str, value: Any) -> bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise self.fail(name, value)

    def parse(self, name: str, text: str) -> bool:
        return parse_bool(name, text)


class Int(Rule):
    """An integer (int or numpy integer, not bool) in ``[low, high]``."""

    def __init__(self, low: int | None = None, high: int | None = None):
        self.low, self.high = low, high
        lo = "-inf" if low is None else f"{low:,}".replace(",", "_")
        hi = "inf" if high is None else f"{high:,}".replace(",", "_")
        self.text = f"an integer in [{lo}, {hi}]" if high is not None else f"an integer >= {lo}" if low is not None \
            else "an integer"

    def check(self, name: str, value: Any) -> int:
        if not _is_int(value) or (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
            raise self.fail(name, value)
        return int(value)

    def parse(self, name: str, text: str) -> int:
        try:
            value = int(text.strip().replace("_", ""))
        except ValueError:
            raise self.fail(name, text) from None
        return self.check(name, value)


class Real(Rule):
    """A finite number (not bool) between ``low`` and ``high``; ``open`` ends exclude their bound."""

    def __init__(self, low: float = -math.inf, high: float = math.inf, low_open: bool = False, high_open: bool = False):
        self.low, self.high, self.low_open, self.high_open = low, high, low_open, high_open
        if math.isinf(low) and math.isinf(high):
            self.text = "a finite number"
        elif math.isinf(high):
            self.text = f"a finite number {'>' if low_open else '>='} {low:g}"
        elif math.isinf(low):
            self.text = f"a finite number {'<' if high_open else '<='} {high:g}"
        else:
            self.text = f"a number in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"

    def check(self, name: str, value: Any) -> float:
        if not _is_real(value) or not _finite(value):
            raise self.fail(name, value)
        v = float(value)
        if v < self.low or v > self.high or (self.low_open and v == self.low) or (self.high_open and v == self.high):
            raise self.fail(name, value)
        return v

    def parse(self, name: str, text: str) -> float:
        try:
            value = float(text.strip())
        except ValueError:
            raise self.fail(name, text) from None
        return self.check(name, value)


class Choice(Rule):
    """One of a fixed set of strings."""

    def __init__(self, *values: str):
        self.values = tuple(values)
        self.text = "one of " + ", ".join(repr(v) for v in values)

    def check(self, name: str, value: Any) -> str:
        if not isinstance(value, str) or value not in self.values:
            raise self.fail(name, value)
        return value


class Maybe(Rule):
    """None (``none`` on the command line) or what ``rule`` accepts."""

    def __init__(self, rule: Rule):
        self.rule = rule
        self.text = f"None or {rule.text}"

    def check(self, name: str, value: Any) -> Any:
        if value is None:
            return None
        try:
            return self.rule.check(name, value)
        except ValueError:
            raise self.fail(name, value) from None

    def parse(self, name: str, text: str) -> Any:
        if text.strip().lower() in NONE_WORDS:
            return None
        try:
            return self.rule.parse(name, text)
        except ValueError:
            raise self.fail(name, text) from None


class Pair(Rule):
    """Two values of ``rule`` as a tuple; on the command line ``A,B`` (or ``AxB``)."""

    def __init__(self, rule: Rule, what: str = "a pair"):
        self.rule = rule
        noun, _, rest = rule.text.removeprefix("a ").removeprefix("an ").partition(" ")
        self.text = f"{what} of {noun}s{' ' + rest if rest else ''}"  # "a pair of numbers in [0, 1]"

    def check(self, name: str, value: Any) -> tuple:
        if not _is_pair(value):
            raise self.fail(name, value)
        return self.rule.check(f"{name}[0]", value[0]), self.rule.check(f"{name}[1]", value[1])

    def parse(self, name: str, text: str) -> tuple:
        parts = text.replace("x", ",").split(",")
        if len(parts) != 2:
            raise self.fail(name, text)
        return self.rule.parse(f"{name}[0]", parts[0]), self.rule.parse(f"{name}[1]", parts[1])


class String(Rule):
    """Any non-empty string."""

    text = "a non-empty string"

    def check(self, name: str, value: Any) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(name, value)
        return value


# --- plain checks ----------------------------------------------------------------------------------
def parse_bool(name: str, text: str) -> bool:
    """Command-line and spec text: true/false/yes/no/1/0 (any case); anything else names the option."""
    low = str(text).strip().lower()
    if low in TRUE_WORDS:
        return True
    if low in FALSE_WORDS:
        return False
    raise ValueError(f"option {name} must be one of {'/'.join(TRUE_WORDS + FALSE_WORDS)}, got {show(text)}")


def check_bool(name: str, value: Any) -> bool:
    """A Python bool, else a ValueError naming ``name``."""
    return Bool().check(name, value)


def check_int(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """An integer in ``[low, high]``, else a ValueError naming ``name`` and the range."""
    return Int(low, high).check(name, value)


def check_real(name: str, value: Any, low: float = -math.inf, high: float = math.inf, low_open: bool = False,
               high_open: bool = False) -> float:
    """A finite number in the range, else a ValueError naming ``name`` and the range."""
    return Real(low, high, low_open, high_open).check(name, value)


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """One of ``choices``, else a ValueError naming ``name`` and the choices."""
    return Choice(*choices).check(name, value)


def check_cell(name: str, value: Any) -> tuple[int, int]:
    """A ``(row, col)`` pair of integers (int or numpy integer); bools, floats, strings and dicts are refused."""
    if not _is_pair(value) or not all(_is_int(v) for v in value):
        raise ValueError(f"{name} must be a (row, col) pair of integers, got {show(value)}")
    return int(value[0]), int(value[1])


def check_seed(name: str, value: Any) -> int | np.random.Generator | None:
    """None, an integer >= 0 or a ``numpy.random.Generator``."""
    if value is None or isinstance(value, np.random.Generator):
        return value
    if not _is_int(value) or value < 0:
        raise ValueError(f"{name} must be None, an integer >= 0 or a numpy.random.Generator, got {show(value)}")
    return int(value)


def check_mapping(name: str, value: Any, allowed: Sequence[str] | None = None) -> dict:
    """A dict (None counts as empty) whose keys, if ``allowed`` is given, are among ``allowed``."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a dict, got {show(value)}")
    if allowed is not None:
        bad = sorted(str(k) for k in set(value) - set(allowed))
        if bad:
            raise ValueError(f"{name} has unknown key(s) {', '.join(bad)}; allowed: {', '.join(allowed)}")
    return dict(value)


# --- files -----------------------------------------------------------------------------------------
def input_file(path: str | os.PathLike, what: str = "file", max_bytes: int | None = MAX_INPUT_BYTES) -> Path:
    """A regular file to read: refuses missing paths, folders, FIFOs, devices, symlink loops and oversized files.

    Checked with ``stat`` before opening, so a FIFO never blocks and ``/dev/zero`` is never read.
    """
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise ValueError(f"{what} must be a path, got {path!r}")
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {p}") from None
    except OSError as exc:  # a symlink loop, a path through a file, a name too long
        raise ValueError(f"{what} {p} cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"{what} {p} is a folder, expected a file")
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode) or \
            stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file"
        raise ValueError(f"{what} {p} is {kind}, expected a regular file")
    if max_bytes is not None and st.st_size > max_bytes:
        raise ValueError(f"{what} {p} is {st.st_size:,} bytes, more than the limit of {max_bytes:,}")
    if not os.access(p, os.R_OK):
        raise ValueError(f"{what} {p} is not readable")
    return p


def output_file(path: str | os.PathLike, what: str = "output file", suffix: str | tuple[str, ...] | None = None,
                create_parent: bool = False) -> Path:
    """A file path to write, checked before any work starts: not a folder, its folder exists (or is made) and is writable."""
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise ValueError(f"{what} must be a path, got {path!r}")
    p = Path(path)
    suffixes = (suffix,) if isinstance(suffix, str) else suffix
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise ValueError(f"{what} {p} must end in {' or '.join(suffixes)}")
    if p.is_dir():
        raise ValueError(f"{what} {p} is a folder, expected a file path")
    parent = p.parent
    if create_parent and not parent.exists():
        _make_dir(parent, what)
    if not parent.is_dir():
        why = "does not exist" if not parent.exists() else "is not a folder"
        raise ValueError(f"{what} {p}: its folder {parent} {why}")
    if not os.access(parent, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ValueError(f"{what} {p} is not writable")
    return p


def output_dir(path: str | os.PathLike, what: str = "output folder") -> Path:
    """A folder to write into (made if missing, with its parents); a file in its place is an error."""
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise ValueError(f"{what} must be a path, got {path!r}")
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{what} {p} is a file, expected a folder")
    if not p.exists():
        _make_dir(p, what)
    if not os.access(p, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {p} is not writable")
    return p


def _make_dir(p: Path, what: str) -> None:
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"{what}: cannot make the folder {p}: {exc.strerror or exc}") from None


# --- dataclass configs -----------------------------------------------------------------------------
def option(default: Any, rule: Rule, doc: str = "") -> Any:
    """A dataclass field with a validation rule and a one-line doc (read by :func:`check_fields` and the CLI)."""
    if isinstance(default, (list, dict, set)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata={"rule": rule, "doc": doc})
    return dataclasses.field(default=default, metadata={"rule": rule, "doc": doc})


def rules_of(cls: Any) -> dict[str, Rule]:
    """Field name -> rule of a config dataclass (fields without a rule are left out)."""
    return {f.name: f.metadata["rule"] for f in dataclasses.fields(cls) if "rule" in f.metadata}


def check_fields(obj: Any) -> None:
    """Check and normalise every ruled field of a dataclass instance in place (frozen ones too)."""
    for name, rule in rules_of(obj).items():
        object.__setattr__(obj, name, rule.check(name, getattr(obj, name)))


def _unknown(cls: Any, keys: Any, what: str) -> None:
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    bad = sorted(str(k) for k in set(keys) - set(names))
    if bad:
        raise ValueError(f"{what} has no option {bad[0]!r}; its options are: {', '.join(names) or 'none'}")


def parse_fields(cls: Any, texts: Mapping[str, str], what: str = "this") -> dict[str, Any]:
    """``{"ants": "80"}`` -> ``{"ants": 80}`` by each field's rule; an unknown key names the allowed ones."""
    _unknown(cls, texts, what)
    rules = rules_of(cls)
    return {k: rules[k].parse(k, v) if k in rules else v for k, v in texts.items()}


def replace_fields(obj: Any, changes: Mapping[str, Any], what: str = "this") -> Any:
    """``dataclasses.replace`` that names an unknown option and the allowed ones first."""
    _unknown(type(obj), changes, what)
    return dataclasses.replace(obj, **changes)


def field_docs(cls: Any) -> dict[str, str]:
    """Field name -> its one-line doc (for ``--help`` texts and ``agv-aco planners``)."""
    return {f.name: f.metadata.get("doc", "") for f in dataclasses.fields(cls)}


class Configured:
    """A registered name with a base config (a frozen dataclass of :func:`option` fields): the planners' and the fleet
    solvers' registry entries share it. A subclass is a dataclass with ``name`` and ``config`` fields and sets
    ``KIND`` (``"planner"``, ``"fleet solver"``), the word its messages name it by."""

    KIND = "entry"
    name: str
    config: Any

    @property
    def defaults(self) -> dict[str, Any]:
        """Option name -> default value, in the config's field order."""
        return {f.name: getattr(self.config, f.name) for f in dataclasses.fields(self.config)}

    @property
    def docs(self) -> dict[str, str]:
        """Option name -> its one-line doc."""
        return field_docs(type(self.config))

    def configure(self, options: Mapping[str, Any]) -> Any:
        """The base config with ``options`` replaced (checked: unknown names and bad values raise ValueError)."""
        return replace_fields(self.config, options, what=f"{self.KIND} {self.name!r}") if options else self.config

    def parse(self, texts: Mapping[str, str]) -> dict[str, Any]:
        """Command-line option text -> typed values by the config's rules (``corner_cutting=flase`` is an error)."""
        return parse_fields(type(self.config), texts, what=f"{self.KIND} {self.name!r}")

    def spec_options(self, spec: str, texts: Mapping[str, str]) -> dict[str, Any]:
        """The typed and checked options of ``spec`` (its ``key=value`` texts split off); errors name the spec."""
        try:
            options = self.parse(texts)
            self.configure(options)
        except ValueError as exc:
            raise ValueError(f"bad spec {spec!r}: {exc}") from None
        return options
