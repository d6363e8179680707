"""Onboard parameters: their definitions, their store, and the MAVLink parameter protocol.

Three layers, each usable without the next:

* `ParamSpec` describes one parameter (name, type, default, range, text).
* `ParamStore` holds the values in a fixed order (index = position in the
  spec list, stable for the life of the process, as the protocol requires),
  checks every write, tells listeners about changes and loads/saves a TOML
  file atomically.
* `ParamProtocol` answers PARAM_REQUEST_LIST, PARAM_REQUEST_READ and
  PARAM_SET with PARAM_VALUE (and STATUSTEXT for errors), sans IO.

Value encoding on the wire
--------------------------
See `autopilot.wire.param_encoding`, shared with the ground station: bytewise
(PX4, our default, announced in AUTOPILOT_VERSION) or C cast (ArduPilot), on the
exact four bytes of the field.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import tempfile
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from autopilot.wire._dialect import mavlink
from autopilot.wire.param_encoding import (
    BYTEWISE,
    C_CAST,
    ENCODING_CAPABILITY,
    INT_TYPES,
    Number,
    RawParamValueMessage,
    check_encoding,
    decode_param_bytes,
    decode_param_value,
    encode_param_bytes,
    encode_param_value,
    f32,
    param_value_bytes,
)
from autopilot.mavlink.util import addressed_to, statustext

__all__ = [
    "BYTEWISE",
    "C_CAST",
    "ParamCounters",
    "ParamFileError",
    "ParamProtocol",
    "ParamSetResult",
    "ParamSpec",
    "ParamStore",
    "decode_param_bytes",
    "decode_param_value",
    "encode_param_bytes",
    "encode_param_value",
    "param_value_bytes",
]

_log = logging.getLogger(__name__)

PARAM_ID_LEN = 16
_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
#: The types a ParamSpec may have (PX4 uses only REAL32 and INT32).
SPEC_TYPES = (mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_UINT8)
_TYPE_NAMES = {
    mavlink.MAV_PARAM_TYPE_REAL32: "REAL32",
    mavlink.MAV_PARAM_TYPE_INT32: "INT32",
    mavlink.MAV_PARAM_TYPE_UINT8: "UINT8",
}
_FLOAT32_MAX = 3.4028234663852886e38
_NAME_RE = re.compile(r"^[\x21-\x7e]{1,16}$")  # printable ASCII, no spaces
_BARE_KEY_RE = re.compile(r"^[A-Za-z0-9_-]+$")


# ==================================================================== specs
@dataclass(frozen=True)
class ParamSpec:
    """The definition of one parameter.

    Parameters
    ----------
    name : str
        1-16 printable ASCII characters without spaces (PX4 style is
        ``GROUP_NAME`` in capitals, not enforced).
    param_type : int
        ``MAV_PARAM_TYPE_REAL32``, ``MAV_PARAM_TYPE_INT32``, or
        ``MAV_PARAM_TYPE_UINT8`` (for booleans and small enums).
    default : int or float
        Must lie within [min, max].  REAL32 values are kept at float32
        precision (what the ground sees).
    min, max : int or float, optional
        Inclusive bounds.  Default: the type's range (for REAL32, the finite
        float32 range).
    description : str
        One line for humans; written as a comment into saved files.
    unit : str
        SI unit, e.g. ``"m/s"``; empty when dimensionless.

    Raises
    ------
    ValueError
        When any of the above does not hold.
    """

    name: str
    param_type: int
    default: Number
    min: Number | None = None
    max: Number | None = None
    description: str = ""
    unit: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            raise ValueError(f"parameter name {self.name!r} must be 1-16 printable ASCII characters, no spaces")
        if self.param_type not in SPEC_TYPES:
            raise ValueError(f"{self.name}: param_type must be REAL32, INT32 or UINT8, got {self.param_type!r}")
        if self.param_type == _REAL32:
            low = -_FLOAT32_MAX if self.min is None else self.min
            high = _FLOAT32_MAX if self.max is None else self.max
            for label, v in (("min", low), ("max", high), ("default", self.default)):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f"{self.name}: {label} must be a finite number, got {v!r}")
                if abs(v) > _FLOAT32_MAX:
                    raise ValueError(f"{self.name}: {label} {v!r} exceeds the float32 range")
            low, high, default = f32(low), f32(high), f32(self.default)
        else:
            _, type_low, type_high = INT_TYPES[self.param_type]
            low = type_low if self.min is None else self.min
            high = type_high if self.max is None else self.max
            values = []
            for label, v in (("min", low), ("max", high), ("default", self.default)):
                ok_bool = isinstance(v, bool) and self.param_type == mavlink.MAV_PARAM_TYPE_UINT8
                if isinstance(v, bool) and not ok_bool:
                    raise ValueError(f"{self.name}: {label} must be an integer, got {v!r}")
                if isinstance(v, float) and v.is_integer():
                    v = int(v)
                if not isinstance(v, int):
                    raise ValueError(f"{self.name}: {label} must be an integer, got {v!r}")
                if not type_low <= v <= type_high:
                    raise ValueError(f"{self.name}: {label} {v} does not fit {_TYPE_NAMES[self.param_type]}")
                values.append(int(v))
            low, high, default = values
        if not low <= high:
            raise ValueError(f"{self.name}: min {low} > max {high}")
        if not low <= default <= high:
            raise ValueError(f"{self.name}: default {default} outside [{low}, {high}]")
        object.__setattr__(self, "min", low)
        object.__setattr__(self, "max", high)
        object.__setattr__(self, "default", default)

    @property
    def is_integer(self) -> bool:
        """True for INT32 and UINT8 parameters."""
        return self.param_type != _REAL32

    def coerce(self, value) -> tuple[Number | None, str | None]:
        """Check ``value`` against type and range.

        Parameters
        ----------
        value : object
            The candidate value.

        Returns
        -------
        (value, reason)
            The value as stored (int, or float32-rounded float) and None, or
            None and the reason for refusing it.
        """
        if isinstance(value, bool):
            if self.param_type != mavlink.MAV_PARAM_TYPE_UINT8:
                return None, f"{self.name}: expected a number, got {value!r}"
            value = int(value)
        if not isinstance(value, (int, float)):
            return None, f"{self.name}: expected a number, got {type(value).__name__}"
        if self.is_integer:
            if isinstance(value, float):
                if not (math.isfinite(value) and value.is_integer()):
                    return None, f"{self.name}: expected an integer, got {value!r}"
                value = int(value)
        else:
            if not math.isfinite(value):
                return None, f"{self.name}: {value!r} is not a finite number"
            if abs(value) > _FLOAT32_MAX * (1 + 2**-24):
                return None, f"{self.name}: {value!r} exceeds the float32 range"
            try:
                value = f32(float(value))
            except OverflowError:
                return None, f"{self.name}: {value!r} exceeds the float32 range"
        if not self.min <= value <= self.max:
            return None, f"{self.name}: {_fmt(value)} outside [{_fmt(self.min)}, {_fmt(self.max)}]"
        return value, None


def _fmt(value: Number) -> str:
    return str(value) if isinstance(value, int) else _f32_repr(value)


@dataclass(frozen=True)
class ParamSetResult:
    """The outcome of `ParamStore.set`.

    Attributes
    ----------
    accepted : bool
        Whether the value was taken.
    value : int or float or None
        The parameter's value after the call (the old one if refused); None
        for an unknown name.
    reason : str or None
        Why it was refused, in words; None when accepted.
    changed : bool
        Whether the stored value actually changed (listeners ran).
    """

    accepted: bool
    value: Number | None
    reason: str | None = None
    changed: bool = False


class ParamFileError(ValueError):
    """A parameter file cannot be read, or holds an unknown or invalid entry.

    Attributes
    ----------
    path : pathlib.Path
        The file.
    entry : str or None
        The offending entry (parameter name), or None for the file as a whole.
    reason : str
        What is wrong with it.
    """

    def __init__(self, path: os.PathLike | str, entry: str | None, reason: str):
        self.path = Path(path)
        self.entry = entry
        self.reason = reason
        where = f"{self.path}: {entry}" if entry is not None else f"{self.path}"
        super().__init__(f"{where}: {reason}")


Listener = Callable[[str, Number], None]
Validator = Callable[[str, Number], "str | None"]


class ParamStore:
    """The parameter values, in a fixed order, with checked writes and change listeners.

    Parameters
    ----------
    specs : iterable of ParamSpec
        The parameters.  Their order fixes the protocol's ``param_index``
        (0-based), which must not change while the vehicle runs.

    Attributes
    ----------
    listener_errors : int
        How many times a listener raised (the exception is logged and
        swallowed; the value stays set).

    Raises
    ------
    ValueError
        On duplicate names or an empty spec list.

    Examples
    --------
    >>> store = ParamStore([ParamSpec("MPC_XY_P", mavlink.MAV_PARAM_TYPE_REAL32, 0.95, 0.0, 2.0)])
    >>> store.set("MPC_XY_P", 3.0).reason
    'MPC_XY_P: 3 outside [0, 2]'
    """

    def __init__(self, specs: Iterable[ParamSpec]) -> None:
        self._specs: tuple[ParamSpec, ...] = tuple(specs)
        if not self._specs:
            raise ValueError("a ParamStore needs at least one parameter")
        self._index: dict[str, int] = {}
        for i, spec in enumerate(self._specs):
            if not isinstance(spec, ParamSpec):
                raise TypeError(f"expected ParamSpec, got {type(spec).__name__}")
            if spec.name in self._index:
                raise ValueError(f"duplicate parameter name {spec.name!r}")
            self._index[spec.name] = i
        self._values: list[Number] = [s.default for s in self._specs]
        self._listeners: list[Listener] = []
        self._validators: list[Validator] = []
        self.listener_errors = 0

    # ------------------------------------------------------------ lookup
    def __len__(self) -> int:
        return len(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __iter__(self) -> Iterator[str]:
        return (s.name for s in self._specs)

    @property
    def specs(self) -> tuple[ParamSpec, ...]:
        """All specs, in index order."""
        return self._specs

    @property
    def names(self) -> tuple[str, ...]:
        """All names, in index order."""
        return tuple(s.name for s in self._specs)

    def spec(self, name: str) -> ParamSpec:
        """The spec of ``name`` (KeyError if unknown)."""
        return self._specs[self._index[name]]

    def index(self, name: str) -> int:
        """The protocol index of ``name`` (KeyError if unknown)."""
        return self._index[name]

    def name_at(self, index: int) -> str:
        """The name at protocol index ``index`` (IndexError if out of range)."""
        if not 0 <= index < len(self._specs):
            raise IndexError(f"parameter index {index} out of range 0..{len(self._specs) - 1}")
        return self._specs[index].name

    def get(self, name: str) -> Number:
        """The current value of ``name`` (KeyError if unknown)."""
        return self._values[self._index[name]]

    def values(self) -> dict[str, Number]:
        """A copy of all values, in index order."""
        return {s.name: v for s, v in zip(self._specs, self._values, strict=True)}

    # ------------------------------------------------------------ writing
    def check(self, name: str, value) -> str | None:
        """Why ``value`` would be refused for ``name``, or None if it would be taken.

        Runs the type and range checks and the validators, changes nothing.
        """
        _, reason = self._validate(name, value)
        return reason

    def _validate(self, name: str, value) -> tuple[Number | None, str | None]:
        if name not in self._index:
            return None, f"unknown parameter {name!r}"
        new, reason = self.spec(name).coerce(value)
        if reason is not None:
            return None, reason
        for validator in self._validators:
            try:
                reason = validator(name, new)
            except Exception as exc:  # noqa: BLE001 - a broken validator refuses, never crashes
                _log.exception("parameter validator raised for %s", name)
                reason = f"{name}: check failed ({type(exc).__name__}: {exc})"
            if reason:
                return None, str(reason)
        return new, None

    def set(self, name: str, value) -> ParamSetResult:
        """Write a parameter after checking it.

        Parameters
        ----------
        name : str
            The parameter.
        value : int or float (or bool for UINT8)
            The new value; floats for integer parameters must be integral.

        Returns
        -------
        ParamSetResult
            Accepted or refused (with a reason and the old value).  Refusal is
            a normal outcome, never an exception.
        """
        new, reason = self._validate(name, value)
        if reason is not None:
            current = self._values[self._index[name]] if name in self._index else None
            return ParamSetResult(False, current, reason)
        changed = self._commit(name, new)
        return ParamSetResult(True, new, None, changed)

    def _commit(self, name: str, value: Number) -> bool:
        i = self._index[name]
        old = self._values[i]
        if type(old) is type(value) and old == value:
            return False
        self._values[i] = value
        self._notify(name, value)
        return True

    def _notify(self, name: str, value: Number) -> None:
        for listener in list(self._listeners):
            try:
                listener(name, value)
            except Exception:  # noqa: BLE001 - one bad listener must not break the protocol
                self.listener_errors += 1
                _log.exception("parameter listener raised for %s", name)

    def reset(self, name: str | None = None) -> None:
        """Set one parameter (or all, when ``name`` is None) back to its default."""
        names = [name] if name is not None else list(self._index)
        for n in names:
            self._commit(n, self.spec(n).default)

    def subscribe(self, callback: Listener) -> Callable[[], None]:
        """Call ``callback(name, value)`` after every change of a value.

        Parameters
        ----------
        callback : callable
            Called once per changed parameter, after the change.  Exceptions
            are logged and counted in `listener_errors`, not propagated.

        Returns
        -------
        callable
            Call it to unsubscribe.
        """
        self._listeners.append(callback)
        return lambda: self._listeners.remove(callback) if callback in self._listeners else None

    def add_validator(self, validator: Validator) -> Callable[[], None]:
        """Add a check run before every write: ``validator(name, value) -> reason or None``.

        Use it for cross-parameter rules or for refusing values the
        controller cannot be designed for.  A validator that raises refuses
        the write.

        Returns
        -------
        callable
            Call it to remove the validator.
        """
        self._validators.append(validator)
        return lambda: self._validators.remove(validator) if validator in self._validators else None

    # ------------------------------------------------------------ files
    def dumps(self, overrides: Mapping[str, Number] | None = None) -> str:
        """The values as TOML text: one ``NAME = value`` per parameter, with comments.

        ``overrides`` (name -> value) are written instead of the current
        values of those names (the autopilot keeps scheduled faults out of
        its stored parameters this way).
        """
        overrides = overrides or {}
        lines = [
            "# quadpilot parameters (written by ParamStore.save).",
            "# One NAME = value per parameter; unknown names are an error when loading.",
            "",
        ]
        for spec, value in zip(self._specs, self._values, strict=True):
            text = spec.description.replace("\n", " ").strip()
            unit = f" [{spec.unit}]" if spec.unit else ""
            about = f"{text}{unit}: " if text or unit else ""
            lines.append(
                f"# {about}{_TYPE_NAMES[spec.param_type]}, "
                f"range {_toml_number(spec.min)}..{_toml_number(spec.max)}, default {_toml_number(spec.default)}"
            )
            key = spec.name if _BARE_KEY_RE.match(spec.name) else _toml_string(spec.name)
            lines.append(f"{key} = {_toml_number(overrides.get(spec.name, value))}")
        return "\n".join(lines) + "\n"

    def save(self, path: os.PathLike | str, overrides: Mapping[str, Number] | None = None) -> None:
        """Write all values (see `dumps` for ``overrides``) to ``path`` atomically.

        The text goes to a temporary file in the same directory, is flushed
        and fsync'ed, then renamed over ``path`` with ``os.replace``; the
        directory is fsync'ed afterwards where the platform allows.  If any
        step fails the old file is untouched and the temporary file removed.

        Parameters
        ----------
        path : path-like
        """
        _atomic_write_text(Path(path), self.dumps(overrides))

    def load(self, path: os.PathLike | str, skipped: list[tuple[str, str]] | None = None) -> list[str]:
        """Read values from a TOML file written by `save` (or by hand).

        Every entry is checked before any is applied, so a bad file changes
        nothing.  Parameters missing from the file keep their current value.

        Parameters
        ----------
        path : path-like
        skipped : list, optional
            Given, a bad entry (unknown name, wrong type, out of range) is
            left out and ``(name, reason)`` appended here instead of raising:
            for the vehicle's own stored parameters, which an upgrade may
            have renamed or re-ranged (PX4 skips what it no longer knows).
            A file that cannot be read or parsed still raises.

        Returns
        -------
        list of str
            The names whose value changed (listeners were called for them).

        Raises
        ------
        ParamFileError
            When the file cannot be read or parsed, or an entry is unknown,
            of the wrong type, out of range or refused by a validator; the
            error names the file and the entry.
        """
        path = Path(path)
        try:
            with open(path, "rb") as f:
                data = tomllib.load(f)
        except OSError as exc:
            raise ParamFileError(path, None, f"cannot read: {exc.strerror or exc}") from exc
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ParamFileError(path, None, f"not valid TOML: {exc}") from exc
        staged: list[tuple[str, Number]] = []
        for name, value in data.items():
            if name not in self._index:
                reason = "unknown parameter"
            elif isinstance(value, (dict, list, str)) or not isinstance(value, (int, float)):
                reason = f"expected a number, got {type(value).__name__}"
            else:
                new, reason = self._validate(name, value)
            if reason is not None:
                if skipped is None:
                    raise ParamFileError(path, name, reason)
                skipped.append((name, reason))
                continue
            staged.append((name, new))
        return [name for name, value in staged if self._commit(name, value)]


def _f32_repr(value: float) -> str:
    """The shortest decimal text that reads back as the same float32 (e.g. ``0.1``)."""
    value = float(value)
    for digits in range(6, 18):
        text = f"{value:.{digits}g}"
        try:
            if f32(float(text)) == f32(value):
                return text
        except OverflowError:  # pragma: no cover - only near the float32 limit
            continue
    return repr(value)


def _toml_number(value: Number) -> str:
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, int):
        return str(value)
    text = _f32_repr(value)  # valid TOML for finite floats
    if "e" not in text and "." not in text:
        text += ".0"
    return text


def _toml_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return f'"{escaped}"'


def _atomic_write_text(path: Path, text: str) -> None:
    directory = path.parent if str(path.parent) else Path(".")
    try:
        mode = os.stat(path).st_mode & 0o777
    except FileNotFoundError:
        mode = 0o644
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp_name, mode)
        os.replace(tmp_name, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        raise
    # make the rename itself durable (POSIX); not possible everywhere
    with contextlib.suppress(OSError, AttributeError):
        dir_fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


# ==================================================================== protocol
@dataclass
class ParamCounters:
    """What `ParamProtocol` has handled.

    Attributes
    ----------
    list_requests, read_requests : int
        PARAM_REQUEST_LIST and PARAM_REQUEST_READ received (for us).
    sets_accepted, sets_refused : int
        PARAM_SET outcomes (refused includes unknown names).
    unknown : int
        Reads or writes naming a parameter we do not have.
    ignored : int
        Parameter messages addressed to another system or component.
    """

    list_requests: int = 0
    read_requests: int = 0
    sets_accepted: int = 0
    sets_refused: int = 0
    unknown: int = 0
    ignored: int = 0


@dataclass
class ParamProtocol:
    """The vehicle side of the MAVLink parameter protocol, without IO.

    Parameters
    ----------
    store : ParamStore
        The values served and written.
    system_id, component_id : int
        Our address; requests for another target are ignored (target 0 is
        broadcast and accepted).
    encoding : {"bytewise", "c_cast"}
        How integer values travel in the float field.  Bytewise (default)
        matches the PX4 autopilot type we announce.
    statustext : callable
        ``statustext(text, severity) -> list of messages``; the module
        helper by default.

    Notes
    -----
    Behaviour, with its source:

    * PARAM_REQUEST_LIST: all PARAM_VALUEs at once, in index order, with
      ``param_count`` and ``param_index`` set (the spec allows pacing; the
      transport may spread them out).
    * PARAM_REQUEST_READ: ``param_index`` >= 0 reads by index and ignores the
      name; -1 reads by name (spec).  An unknown name or index gets no
      PARAM_VALUE but PARAM_ERROR (MAV_PARAM_ERROR_DOES_NOT_EXIST, addressed
      to the asker, as PX4's mavlink_parameters.cpp sends it) and a STATUSTEXT.
    * PARAM_SET: always answered with PARAM_VALUE holding the value now in
      effect, the new one if accepted, the old one if refused (spec: "must
      acknowledge ... even if the write operation fails"), plus a STATUSTEXT
      with the reason on refusal.  An unknown name has no value to report: it
      gets PARAM_ERROR (DOES_NOT_EXIST) at once, as PX4 answers, so a client
      stops retrying, and a STATUSTEXT.  A retried PARAM_SET
      is simply applied again, so it gets the same PARAM_VALUE.
    * The type in PARAM_SET must match the parameter's kind: REAL32 for float
      parameters, any integer type of up to 32 bits for integer parameters
      (the value is decoded by the *declared* type).
    """

    store: ParamStore
    system_id: int
    component_id: int
    encoding: str = BYTEWISE
    statustext: Callable[[str, int], list] = statustext
    counters: ParamCounters = field(default_factory=ParamCounters)

    #: The message types `handle` acts on.
    MESSAGE_TYPES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})

    def __post_init__(self) -> None:
        check_encoding(self.encoding)
        self._handling = False
        self._pending: dict[str, None] = {}
        self._unsubscribe = self.store.subscribe(self._on_change)

    # ------------------------------------------------------------ capability
    @property
    def capability_flags(self) -> int:
        """The AUTOPILOT_VERSION ``capabilities`` bit(s) announcing our encoding."""
        return ENCODING_CAPABILITY[self.encoding]

    # ------------------------------------------------------------ messages
    def value_message(self, name: str):
        """The PARAM_VALUE message reporting ``name`` (KeyError if unknown)."""
        spec = self.store.spec(name)
        raw = encode_param_bytes(self.store.get(name), spec.param_type, self.encoding)
        return RawParamValueMessage(name.encode("ascii"), raw, spec.param_type, len(self.store), self.store.index(name))

    def all_value_messages(self) -> list:
        """PARAM_VALUE for every parameter, in index order."""
        return [self.value_message(name) for name in self.store]

    def _on_change(self, name: str, value: Number) -> None:
        if not self._handling:
            self._pending[name] = None

    @property
    def changes_pending(self) -> bool:
        """Some value changed outside the protocol since the last `pending_messages`."""
        return bool(self._pending)

    def pending_messages(self) -> list:
        """PARAM_VALUEs for values changed outside the protocol since the last call.

        The spec wants PARAM_VALUE broadcast whenever a parameter changes;
        changes made through `handle` are already answered, this covers the
        rest (e.g. `ParamStore.load` or the autopilot writing a value).

        Returns
        -------
        list of PARAM_VALUE messages
        """
        if not self._pending:
            return []  # most control samples: nothing changed
        names, self._pending = list(self._pending), {}
        return [self.value_message(n) for n in names]

    # ------------------------------------------------------------ handling
    def handle(self, msg, now_s: float) -> list:
        """React to one incoming message.

        Parameters
        ----------
        msg : pymavlink message
            Any message; those not in `MESSAGE_TYPES` are ignored.
        now_s : float
            Current time in seconds (unused: the protocol has no timers on
            the vehicle side; kept for a uniform interface).

        Returns
        -------
        list of pymavlink messages
            The replies, in sending order (empty if none).
        """
        kind = msg.get_type()
        if kind not in self.MESSAGE_TYPES:
            return []
        if not addressed_to(msg, self.system_id, self.component_id):
            self.counters.ignored += 1
            return []
        self._handling = True
        try:
            if kind == "PARAM_REQUEST_LIST":
                self.counters.list_requests += 1
                return self.all_value_messages()
            if kind == "PARAM_REQUEST_READ":
                self.counters.read_requests += 1
                return self._read(msg)
            return self._set(msg)
        finally:
            self._handling = False

    def _does_not_exist(self, msg, name: str, index: int) -> mavlink.MAVLink_param_error_message:
        """PARAM_ERROR for a name (index -1) or an index we do not have, to the one who asked."""
        self.counters.unknown += 1
        return mavlink.MAVLink_param_error_message(
            msg.get_srcSystem(), msg.get_srcComponent(), name.encode("ascii", errors="replace")[:16], index,
            mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST,
        )

    def _read(self, msg) -> list:
        if msg.param_index >= 0:
            try:
                name = self.store.name_at(msg.param_index)
            except IndexError:
                return [self._does_not_exist(msg, "", msg.param_index)] + self.statustext(
                    f"Param index {msg.param_index} unknown (0..{len(self.store) - 1})",
                    mavlink.MAV_SEVERITY_INFO,
                )
            return [self.value_message(name)]
        name = _param_name(msg)
        if name not in self.store:
            return [self._does_not_exist(msg, name, -1)] + self.statustext(
                f"Unknown param: {name}", mavlink.MAV_SEVERITY_INFO
            )
        return [self.value_message(name)]

    def _set(self, msg) -> list:
        name = _param_name(msg)
        if name not in self.store:
            self.counters.sets_refused += 1
            return [self._does_not_exist(msg, name, -1)] + self.statustext(
                f"Unknown param: {name}", mavlink.MAV_SEVERITY_WARNING
            )
        spec = self.store.spec(name)
        reason = None
        value = None
        declared = msg.param_type
        if (spec.is_integer and declared not in INT_TYPES) or (not spec.is_integer and declared != _REAL32):
            reason = f"{name}: wrong type {_type_label(declared)} (is {_TYPE_NAMES[spec.param_type]})"
        else:
            value = decode_param_bytes(param_value_bytes(msg), declared, self.encoding)
        if reason is None:
            result = self.store.set(name, value)
            reason = result.reason
        replies = [self.value_message(name)]
        if reason is None:
            self.counters.sets_accepted += 1
        else:
            self.counters.sets_refused += 1
            replies += self.statustext(reason, mavlink.MAV_SEVERITY_WARNING)
        return replies


def _param_name(msg) -> str:
    name = msg.param_id
    if isinstance(name, bytes):
        name = name.decode("ascii", errors="replace")
    return name.split("\x00", 1)[0]


def _type_label(param_type: int) -> str:
    entry = mavlink.enums["MAV_PARAM_TYPE"].get(param_type)
    name = getattr(entry, "name", "") if entry is not None else ""
    return name.removeprefix("MAV_PARAM_TYPE_") if name else str(param_type)
