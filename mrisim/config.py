"""What every configuration file of mrisim shares: the strict model base, the
one YAML loader, the one grid-value syntax and the one-line error format.

Scenarios, sweeps, studies and phantoms are YAML files validated by pydantic
models derived from :class:`StrictModel` (unknown keys are errors, models are
immutable). :func:`load_yaml` is the only place that reads such a file, and
:func:`format_validation_error` the only place that turns a pydantic
:class:`~pydantic.ValidationError` into the one line of the
:class:`~mrisim.errors.MrisimInputError` the command line prints
(:func:`validate_model` validates a file's mapping with it).

The YAML dialect is PyYAML's safe subset with two corrections to YAML 1.1:
a mapping with a repeated key is an error (YAML 1.1 silently keeps the last),
and ``1e-4`` is a float as in YAML 1.2 (YAML 1.1 reads it as a string).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Collection, Mapping
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
import yaml
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict, ValidationError

from mrisim.errors import MrisimInputError

__all__ = [
    "StrictModel",
    "Label",
    "LABEL_PATTERN",
    "GridValues",
    "expand_values",
    "parse_yaml",
    "load_yaml",
    "format_validation_error",
    "require_unique",
    "validate_model",
    "Int",
    "Bool",
    "FiniteFloat",
    "PositiveFloat",
    "NonNegativeFloat",
]

#: What a label in results and file names may hold: letters, digits and ``_ . + -``,
#: starting with a letter, digit or ``_`` (so never ``.``, ``..`` or a hidden name).
LABEL_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.+-]*$"

Label = Annotated[str, Field(pattern=LABEL_PATTERN, min_length=1, max_length=100)]

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Base of every configuration model: unknown keys are errors, instances immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


# --------------------------------------------------------------------------- grid values


#: The most values one grid key may expand to (a range of 10**9 seeds would not fit in memory).
MAX_GRID_VALUES = 100_000


def expand_values(values: Any) -> Any:
    """The grid-value syntax of sweeps and studies, expanded to a list.

    A list stays as it is; ``{range: [start, stop(, step)]}`` (integers, stop
    excluded), ``{linspace: [start, stop, n]}`` and ``{logspace: [start_exp,
    stop_exp, n]}`` become lists (floats rounded to 12 significant digits, so
    that ``1e-08`` reads back as written), of at most :data:`MAX_GRID_VALUES`
    values (counted before any is made). Anything else is returned unchanged
    for the model to reject.
    """
    if not isinstance(values, dict):
        return values
    allowed = (
        "a list, or one of {range: [start, stop(, step)]}, {linspace: [start, stop, n]}, "
        "{logspace: [start_exp, stop_exp, n]}"
    )
    if len(values) != 1:
        raise ValueError(f"values: {allowed}")
    ((kind, args),) = values.items()
    if kind not in ("range", "linspace", "logspace") or not isinstance(args, list):
        raise ValueError(f"values: {allowed}")
    if kind == "range":
        ints = all(isinstance(a, int) and not isinstance(a, bool) for a in args)
        if not ints or not 2 <= len(args) <= 3 or (len(args) == 3 and args[2] == 0):
            raise ValueError("range: [start, stop(, step)] of integers, step not 0 (stop excluded)")
        _check_count(kind, len(range(*args)))
        return list(range(*args))
    n = args[2] if len(args) == 3 else None
    if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        raise ValueError(f"{kind}: [start, stop, n] with an integer n >= 1")
    _check_count(kind, n)
    if not all(isinstance(a, int | float) and not isinstance(a, bool) for a in args[:2]):
        raise ValueError(f"{kind}: start and stop must be numbers")
    grid = np.logspace if kind == "logspace" else np.linspace
    return [float(f"{v:.12g}") for v in grid(float(args[0]), float(args[1]), n)]


def _check_count(kind: str, n: int) -> None:
    if n > MAX_GRID_VALUES:
        raise ValueError(f"{kind}: {n} values; at most {MAX_GRID_VALUES} per grid key")


#: A non-empty list of values, written as a list or in the :func:`expand_values` syntax.
GridValues = Annotated[list[Any], BeforeValidator(expand_values), Field(min_length=1)]


# --------------------------------------------------------------------------- YAML


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, with duplicate keys refused and YAML 1.2 ints and floats."""


def _construct_mapping(loader: _Loader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in out
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, f"unhashable key {key!r}", key_node.start_mark
            ) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.2's float: '1e-4' and '2E3' are numbers, not strings.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


# YAML 1.2's int (core schema): decimal digits (a leading zero is still decimal: 0100 is 100),
# 0o octal and 0x hexadecimal; not YAML 1.1's 0100 octal, 0b binary, 1_000 or 1:30 sexagesimal.
_INT_12 = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:int"]
    for first, resolvers in _Loader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:int", _INT_12, list("-+0123456789"))


def _construct_int(loader: _Loader, node: yaml.ScalarNode) -> int:
    text = loader.construct_scalar(node)
    if text.startswith(("0o", "0x")):
        return int(text[2:], 8 if text[1] == "o" else 16)
    return int(text, 10)


_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)


#: Deepest nesting of mappings and lists a file may have.
MAX_DEPTH = 64
#: Most values a file may hold once its aliases are expanded (a YAML alias bomb has billions).
MAX_VALUES = 200_000


def _expanded_size(obj: Any, source: str, depth: int, sizes: dict[int, int], path: set[int]) -> int:
    """Values in ``obj`` with every alias expanded; refuses deep, huge or recursive documents."""
    if not isinstance(obj, dict | list):
        return 1
    key = id(obj)
    if key in path:
        raise MrisimInputError(f"{source}: a YAML alias refers to itself (a recursive document)")
    if key in sizes:
        return sizes[key]
    if depth > MAX_DEPTH:
        raise MrisimInputError(f"{source}: nested more than {MAX_DEPTH} levels deep")
    path.add(key)
    children = list(obj.keys()) + list(obj.values()) if isinstance(obj, dict) else obj
    total = 1
    for child in children:
        total += _expanded_size(child, source, depth + 1, sizes, path)
        if total > MAX_VALUES:
            raise MrisimInputError(
                f"{source}: more than {MAX_VALUES} values once its aliases are expanded"
            )
    path.discard(key)
    sizes[key] = total
    return total


def parse_yaml(text: str, *, source: str) -> Any:
    """Parse YAML text with mrisim's dialect; errors are one line naming ``source``.

    Besides YAML errors and repeated keys, a document nested more than
    :data:`MAX_DEPTH` levels, holding more than :data:`MAX_VALUES` values once
    its aliases are expanded, or with a recursive alias is refused.
    """
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise MrisimInputError(f"{source}: not valid YAML{where}: {problem}") from None
    except RecursionError:
        raise MrisimInputError(f"{source}: nested more than {MAX_DEPTH} levels deep") from None
    _expanded_size(data, source, 0, {}, set())
    return data


def load_yaml(path: str | Path, *, what: str) -> Any:
    """Read and parse a YAML file.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file is (``"scenario"``, ``"sweep"``), for the messages.

    Raises
    ------
    MrisimInputError
        If the file is missing or unreadable, or is not valid YAML.
    """
    path = Path(path)
    if not path.is_file():
        raise MrisimInputError(f"{path}: {what} file not found")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise MrisimInputError(f"{path}: not UTF-8 text; save the {what} file as UTF-8") from None
    except OSError as exc:
        raise MrisimInputError(f"{path}: cannot read {what} file: {exc.strerror}") from None
    return parse_yaml(text, source=str(path))


# --------------------------------------------------------------------------- errors


def _location(loc: tuple[Any, ...]) -> str:
    text = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in loc)
    return text.replace(".[", "[")


def format_validation_error(
    exc: ValidationError,
    source: str,
    *,
    first_only: bool = False,
    show_input: bool = False,
    union_tags: Collection[str] = (),
    tag_name: str = "type",
    allowed_keys: Callable[[tuple[Any, ...]], str] | None = None,
) -> str:
    """One line for a :class:`~pydantic.ValidationError`: ``source: field.path: message``.

    The only formatter of validation errors: every file kind's message comes
    from here (:func:`validate_model`, the estimator parameters, the phantoms).

    Parameters
    ----------
    exc : ValidationError
        What pydantic raised.
    source : str
        The file (or the place), first in the message.
    first_only : bool, keyword-only
        Only the first error (an unknown key before any other: it usually
        explains a "missing" one), then ``[and N more errors]``; default every
        error, joined by ``'; '``.
    show_input : bool, keyword-only
        Append the offending value, `` (got VALUE)``, unless it is a mapping.
    union_tags : collection of str, keyword-only
        The tags of a discriminated union in the model: they are dropped from
        the field path (``shapes[3].disk.radius_mm`` reads ``shapes[3].radius_mm``),
        and an unknown or missing tag reads ``unknown TAG_NAME 'x'; allowed: ...``
        or ``missing key 'type'; allowed: ...``.
    tag_name : str, keyword-only
        What a union tag names, for those messages (``"shape type"``).
    allowed_keys : callable, keyword-only
        Given an unknown key's location, the keys allowed there: the message
        reads ``unknown key; allowed keys: ...``.
    """
    errors = exc.errors()
    if first_only:
        errors = sorted(errors, key=lambda e: e["type"] != "extra_forbidden")[:1]
    parts = []
    for err in errors:
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p in union_tags))
        msg = _error_message(err, show_input=show_input, union_tags=union_tags, tag_name=tag_name)
        if err["type"] == "extra_forbidden" and allowed_keys is not None:
            msg += f"; allowed keys: {allowed_keys(tuple(err['loc']))}"
        parts.append(f"{_location(loc) or '(top level)'}: {msg}")
    more = len(exc.errors()) - len(errors)
    tail = f" [and {more} more error{'s' if more > 1 else ''}]" if more else ""
    return f"{source}: " + "; ".join(parts) + tail


def _error_message(
    err: Any, *, show_input: bool, union_tags: Collection[str], tag_name: str
) -> str:
    """What one pydantic error says, without its location."""
    if err["type"] == "extra_forbidden":
        return "unknown key"
    allowed = ", ".join(union_tags)
    if union_tags and err["type"] == "union_tag_invalid":
        return f"unknown {tag_name} {err['ctx']['tag']!r}; allowed: {allowed}"
    if union_tags and err["type"] == "union_tag_not_found":
        return f"missing key {err['ctx']['discriminator']}; allowed: {allowed}"
    msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    got = err.get("input")
    return f"{msg} (got {got!r})" if show_input and not isinstance(got, Mapping) else msg


def require_unique(names: list[str], what: str, *, hint: str = "") -> None:
    """Raise ``ValueError`` naming the repeated entries of ``names``.

    The one unique-names check of every file kind (estimator labels, trace,
    factor and seed names), for a field validator to call.

    Parameters
    ----------
    names : list of str
        The names, in file order.
    what : str
        What they name, plural (``"estimator labels"``).
    hint : str, optional
        Appended after the repeated names (``"give one a name"``).
    """
    seen: set[str] = set()
    dupes = sorted({str(n) for n in names if n in seen or seen.add(n)})
    if dupes:
        tail = f"; {hint}" if hint else ""
        raise ValueError(f"{what} must be unique; repeated: {', '.join(dupes)}{tail}")


def validate_model(
    model: type[M],
    data: Any,
    *,
    source: str,
    what: str,
    extra: dict[str, Any] | None = None,
    context: dict[str, Any] | None = None,
    check: Callable[[Any], None] | None = None,
) -> M:
    """Validate a parsed file's mapping with ``model``; errors are one line.

    Parameters
    ----------
    model : type of BaseModel
        The file's model.
    data : object
        What :func:`load_yaml` returned.
    source : str
        The file, for messages.
    what : str
        What the file is, for the message when ``data`` is not a mapping.
    extra : dict, optional
        Fields set by mrisim, not by the file (such as the file's folder); a
        file that names one of them is refused as having an unknown key.
    context : dict, optional
        Validation context handed to the model's validators (``base_dir``:
        the file's folder, where a plug-in module may lie).
    check : callable, optional
        Called with ``data`` first (a mapping); may raise MrisimInputError.

    Raises
    ------
    MrisimInputError
        Naming ``source``, the field and what is allowed.
    """
    if not isinstance(data, dict):
        raise MrisimInputError(f"{source}: a {what} must be a YAML mapping of keys to values")
    extra = extra or {}
    internal = sorted(set(extra) & set(data))
    if internal:
        raise MrisimInputError(f"{source}: {internal[0]}: unknown key")
    if check is not None:
        check(data)
    try:
        return model.model_validate({**data, **extra}, context=context)
    except ValidationError as exc:
        raise MrisimInputError(format_validation_error(exc, source)) from None


# --------------------------------------------------------------------------- value types
# Strict: a YAML string ("64"), a float (64.0) or a boolean is not an integer, and a
# string is not a number; an integer is accepted where a number is asked for.

#: An integer (no string, float or boolean).
Int = Annotated[int, Strict()]
#: true or false (no string, no number).
Bool = Annotated[bool, Strict()]
#: A finite number.
FiniteFloat = Annotated[float, Strict(), Field(allow_inf_nan=False)]
#: A finite number > 0.
PositiveFloat = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
#: A finite number >= 0.
NonNegativeFloat = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
