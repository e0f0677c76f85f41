"""What a stage is: its number, name, level, run function, needs, parameters and result type.

A stage's ``run(inputs, params, out_dir)`` receives a dict with the upstream results by stage
name (plus ``"session_dir"``/``"subject"`` for the first session stage, ``"study"`` and
``"sessions"`` for study stages, ``"skipped"`` with the reasons of the stages it needs or wants
that did not run, and ``"folders"`` with the output folder of every upstream result), a dict
holding only this stage's parameters, and a fresh folder for its files. It returns an instance of its declared
result type (a picklable dataclass), handed to the stages downstream, or raises
:class:`StageSkipped` when it cannot run on this input.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

from pipeline.errors import JumplabError, quote

LEVELS = ("session", "study")


@dataclass(frozen=True)
class Param:
    """A stage parameter: its default value, a one-line description with units, and the
    values it may take: bounds ``ge``/``gt``/``le``/``lt`` for a number (or for each number
    of a list), ``choices`` for a string (or each string of a list). A number must also be
    finite. The default itself must pass (checked when the stage is declared)."""

    default: Any
    doc: str
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        problem = self.problem(self.default)
        if problem:
            raise ValueError(f"the default {self.default!r} must be {problem}")

    def allowed(self) -> str:
        """The allowed values in words, e.g. ``"a finite number > 0 and <= 30"``."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        bounds = [
            f"{op} {v}" if isinstance(v, int) else f"{op} {v:g}"
            for op, v in ((">=", self.ge), (">", self.gt), ("<=", self.le), ("<", self.lt))
            if v is not None
        ]
        return " and ".join(bounds)

    def problem(self, value: Any) -> str | None:
        """What ``value`` (already of the default's kind) must be instead ("a finite number",
        ">= 0"), or None when it is allowed."""
        items = value if isinstance(value, list) else [value]
        for item in items:
            if isinstance(item, bool):
                continue
            if isinstance(item, int | float):
                if not math.isfinite(item):
                    return "a finite number"
                if (
                    (self.ge is not None and not item >= self.ge)
                    or (self.gt is not None and not item > self.gt)
                    or (self.le is not None and not item <= self.le)
                    or (self.lt is not None and not item < self.lt)
                ):
                    return self.allowed()
            elif isinstance(item, str) and self.choices is not None and item not in self.choices:
                return self.allowed()
        return None


@dataclass(frozen=True)
class Stage:
    """One step of the pipeline (see the module docstring for the ``run`` contract)."""

    number: int
    name: str
    level: str  # one of LEVELS
    run: Callable[[dict[str, Any], dict[str, Any], Any], Any]
    needs: tuple[str, ...] = ()
    params: Mapping[str, Param] = field(default_factory=dict)
    wants: tuple[str, ...] = ()  # optional upstream stages: passed and keyed when they ran
    title: str = ""
    result: type | None = None  # the type ``run`` returns; checked after every run

    @property
    def folder(self) -> str:
        """The stage's output folder name, ``NN_<name>``."""
        return f"{self.number:02d}_{self.name}"

    @classmethod
    def from_module(cls, module: ModuleType, level: str) -> Stage:
        """The stage declared by a module named ``sNN_<name>``: its ``run``, ``RESULT`` and
        ``TITLE``, and optionally ``NEEDS``, ``WANTS`` and ``PARAMS``."""
        short = module.__name__.rsplit(".", 1)[-1]
        if not (short[0] == "s" and short[1:3].isdigit() and short[3] == "_"):
            raise ValueError(f"a stage module is named sNN_<name>, not {short!r}")
        if level not in LEVELS:
            raise ValueError(f"level must be one of {LEVELS}, not {level!r}")
        return cls(
            number=int(short[1:3]),
            name=short[4:],
            level=level,
            run=module.run,
            needs=tuple(getattr(module, "NEEDS", ())),
            params=dict(getattr(module, "PARAMS", {})),
            wants=tuple(getattr(module, "WANTS", ())),
            title=module.TITLE,
            result=module.RESULT,
        )


class StageSkipped(Exception):  # noqa: N818 - a control-flow signal, not an error
    """Raised by a stage that cannot run on this input; the reason goes to the report."""


def resolve_params(
    stages: Iterable[Stage], overrides: Mapping[str, Mapping[str, Any]], path: Any = None
) -> dict:
    """Defaults of every stage's parameters, updated with ``[parameters.<stage>]`` overrides
    (from the file ``path``). The first of :func:`parameter_problems` is raised as a
    :class:`JumplabError`.
    """
    stages = list(stages)
    problems = parameter_problems(stages, overrides, path)
    if problems:
        raise problems[0]
    resolved = {s.name: {k: p.default for k, p in s.params.items()} for s in stages}
    for stage_name, values in overrides.items():
        resolved[stage_name].update(values)
    return resolved


def parameter_problems(
    stages: Iterable[Stage], overrides: Any, path: Any = None
) -> list[JumplabError]:
    """Every problem of ``[parameters.<stage>]`` overrides (the one check of ``jumplab
    validate`` and ``jumplab study``): an unknown stage or parameter, a value of another kind
    than the default, a number not finite or outside its declared range, a string not among
    its choices. Each names ``path`` (study.toml), the table and the key."""
    by_name = {s.name: s for s in stages}
    out: list[JumplabError] = []
    if not isinstance(overrides, Mapping):  # the study schema reports it
        return []
    for stage_name, values in overrides.items():
        if stage_name not in by_name:
            out.append(
                JumplabError(
                    f"unknown stage {stage_name!r} in [parameters]; stages are {sorted(by_name)}",
                    path=path,
                    where=f"[parameters.{stage_name}]",
                )
            )
            continue
        if not isinstance(values, Mapping):  # the study schema reports it
            continue
        declared = by_name[stage_name].params
        for key, value in values.items():
            where = f"[parameters.{stage_name}], key {key}"
            if key not in declared:
                out.append(
                    JumplabError(
                        f"stage {stage_name!r} has no parameter {key!r}; it has {sorted(declared)}",
                        path=path,
                        where=where,
                    )
                )
                continue
            param = declared[key]
            if not _same_kind(param.default, value):
                problem = f"{_kind(param.default)} like its default {param.default!r}"
            else:
                problem = param.problem(value)
            if problem:
                out.append(
                    JumplabError(
                        f"{key} = {quote(value)} must be {problem}", path=path, where=where
                    )
                )
    return out


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "true or false"
    if isinstance(value, int | float):
        return "an integer" if isinstance(value, int) else "a number"
    return {str: "a string", list: "a list"}.get(type(value), type(value).__name__)


def _same_kind(default: Any, value: Any) -> bool:
    """An override may replace a default only by a value of the same kind (an integer may
    stand for a float, not the other way round; a list's items as the default's)."""
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(default, bool) and isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, int | float)
    if isinstance(default, list):
        return isinstance(value, list) and (
            not default or all(_same_kind(default[0], v) for v in value)
        )
    return isinstance(value, type(default))


def order_stages(stages: Iterable[Stage]) -> list[Stage]:
    """Stages sorted by number, after checking every ``needs`` names an earlier stage."""
    ordered = sorted(stages, key=lambda s: s.number)
    seen: set[str] = set()
    for s in ordered:
        missing = [n for n in (*s.needs, *s.wants) if n not in seen]
        if missing:
            raise ValueError(f"stage {s.name} needs {missing}, which do not come before it")
        seen.add(s.name)
    return ordered


def select_stages(
    stages: Sequence[Stage], until: str | None = None, only: str | None = None
) -> tuple[list[Stage], str | None]:
    """The stages to consider (those up to ``until`` or ``only``) and the one to run alone."""
    ordered = order_stages(stages)
    names = [s.name for s in ordered]
    for value, flag in ((until, "--until"), (only, "--only")):
        if value is not None and value not in names:
            raise JumplabError(f"{flag} {value!r} is not a stage; stages are {', '.join(names)}")
    stop = only or until
    if stop is not None:
        ordered = ordered[: names.index(stop) + 1]
    return ordered, only
