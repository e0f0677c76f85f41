"""Running one stage for one unit, and the chain of stages of one unit.

A unit is a session (``<subject>/<session>``) or the study. :func:`run_chain` runs the unit's
stages, each after those it needs and wants (in order, or at the same time in worker processes);
a stage whose needs were skipped or failed is skipped too, with the reason.
A :class:`~pipeline.errors.JumplabError` fails the stage (the reason is the error's sentence);
any other exception is an internal error whose traceback goes to the run's log, and the other
units go on.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field, is_dataclass
from pathlib import Path
from typing import Any

from pipeline.engine import cache, store
from pipeline.engine.backends import InProcess, finished
from pipeline.engine.declare import Stage, StageSkipped
from pipeline.errors import JumplabError


@dataclass
class StageOutcome:
    """What happened to one stage on one unit.

    The result of a stage that was cached, or that ran in another process, is read from its
    folder when first asked for (:attr:`result`), so a run that finds everything up to date
    reads no result at all, and worker processes hand back outcomes without their results.
    """

    stage: str
    unit: str
    status: str  # "ran", "cached", "skipped", "failed"
    seconds: float = 0.0
    reason: str = ""
    key: str = ""
    loaded: Any = field(default=None, repr=False)  # the result, once computed or read
    detail: str = ""  # the traceback of an internal error, for the run's log file
    folder: Path | None = None  # the stage's output folder (when it ran or was cached)

    @property
    def result(self) -> Any:
        """The stage's result (None unless it ran or was cached); a stored result that cannot
        be read is a :class:`JumplabError` naming its folder."""
        if self.loaded is None and self.folder is not None and self.status in ("ran", "cached"):
            self.loaded = store.load_result(self.folder, "; rerun with --force")
        return self.loaded

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (to another process) without a result that is stored in its folder."""
        state = dict(self.__dict__)
        if self.folder is not None:
            state["loaded"] = None
        return state


@dataclass
class UnitResult:
    """Outcomes of every stage run for one unit (a session or the study), in order."""

    unit: str
    outcomes: list[StageOutcome] = field(default_factory=list)
    error: str = ""
    unit_dir: Path | None = None

    def outcome(self, stage: str) -> StageOutcome | None:
        """The outcome of ``stage`` when it ran or was cached, else None."""
        for o in self.outcomes:
            if o.stage == stage and o.status in ("ran", "cached"):
                return o
        return None

    def result(self, stage: str) -> Any:
        """The result of ``stage`` when it ran or was cached, else None."""
        o = self.outcome(stage)
        return None if o is None else o.result


def run_stage(
    stage: Stage,
    unit_dir: Path,
    unit: str,
    inputs: Mapping[str, Any],
    params: Mapping[str, Any],
    upstream_keys: Mapping[str, str],
    *,
    force: bool = False,
    cached_only: bool = False,
) -> StageOutcome:
    """Run one stage for one unit, or load its cached result when its key is unchanged.

    With ``cached_only`` the stage is never run: a missing or stale result is a
    :class:`JumplabError` (``--only`` of a later stage needs this one up to date).
    """
    key = cache.stage_key(stage.name, params, upstream_keys)
    found = look_up(stage, unit_dir, unit, key, force=force, cached_only=cached_only)
    return found or _execute(stage, unit_dir, unit, inputs, params, upstream_keys, key)


def look_up(
    stage: Stage,
    unit_dir: Path,
    unit: str,
    key: str,
    *,
    force: bool = False,
    cached_only: bool = False,
) -> StageOutcome | None:
    """The stage's cached outcome when its folder holds a result of ``key`` (its
    :func:`~pipeline.engine.cache.stage_key`; and not ``force``), else None (it must run); see
    :func:`run_stage` for ``cached_only``."""
    folder = unit_dir / stage.folder
    try:
        unit_dir.mkdir(parents=True, exist_ok=True)
        store.recover(folder)
    except OSError as err:
        raise write_error(err, folder) from None
    if (not force or cached_only) and _is_stored(folder, key):
        return StageOutcome(stage.name, unit, "cached", key=key, folder=folder)
    if cached_only:
        why = (
            "it has not run here (or was skipped)"
            if cache.stored_key(folder) is None
            else "its stored output was made with other inputs, parameters or code"
        )
        raise JumplabError(
            f"stage {stage.name!r} has no up-to-date output for {unit}: {why}; run without "
            "--only first",
            path=folder,
        )
    return None


def _execute(
    stage: Stage,
    unit_dir: Path,
    unit: str,
    inputs: Mapping[str, Any],
    params: Mapping[str, Any],
    upstream_keys: Mapping[str, str],
    key: str,
) -> StageOutcome:
    """Run the stage into a temporary folder and swap it in (after :func:`look_up`, with the
    same ``key``: computed once, in the process that looks the stage up)."""
    folder = unit_dir / stage.folder
    try:
        tmp = store.new_temporary(folder)
    except OSError as err:
        raise write_error(err, folder) from None
    t0 = time.perf_counter()
    try:
        result = stage.run(inputs, dict(params), tmp)
        _check_result(stage, result)
        seconds = time.perf_counter() - t0
        provenance = {
            "key": key,
            "stage": stage.name,
            "unit": unit,
            "params": dict(params),
            "upstream": dict(upstream_keys),
            "code": cache.code_version(),
            "versions": cache.package_versions(),
            "seconds": round(seconds, 3),
            "figures": [  # (file, caption) of each figure: the output index reads them here
                [f.file, f.caption] for f in getattr(result, "figures", None) or ()
            ],
        }
        store.write_result(tmp, result)
        cache.write_provenance(tmp, provenance)
        store.swap_in(tmp, folder)
    except StageSkipped as skip:
        store.discard(tmp)
        return StageOutcome(stage.name, unit, "skipped", reason=str(skip), key=key)
    except OSError as err:
        store.discard(tmp)
        if not _under(err, unit_dir):
            raise
        raise write_error(err, folder) from None
    except BaseException:
        store.discard(tmp)
        raise
    return StageOutcome(
        stage.name, unit, "ran", seconds=seconds, key=key, loaded=result, folder=folder
    )


def write_error(err: OSError, folder: Path) -> JumplabError:
    """A failure to write under the output folder as one sentence: the path and the OS's
    reason (a full disk, a read-only folder, ...)."""
    return JumplabError(f"cannot write ({err.strerror or err})", path=err.filename or folder)


def _under(err: OSError, unit_dir: Path) -> bool:
    """Whether ``err`` concerns a path under ``unit_dir`` (or names none: a write to an open
    file, such as a full disk while pickling)."""
    if not err.filename:
        return True
    return Path(unit_dir).resolve() in Path(err.filename).resolve().parents


def _is_stored(folder: Path, key: str) -> bool:
    """Whether ``folder`` holds a finished result of this key (read when first needed); a
    missing or truncated result file makes the stage run again."""
    return cache.stored_key(folder) == key and store.is_complete(folder)


def _check_result(stage: Stage, result: Any) -> None:
    """A stage returns an instance of its declared result type, a dataclass."""
    if stage.result is None:
        return
    if not (isinstance(result, stage.result) and is_dataclass(result)):
        raise TypeError(
            f"stage {stage.name} returned {type(result).__name__}, expected the dataclass "
            f"{stage.result.__name__}"
        )


def run_chain(
    stages: Sequence[Stage],
    unit_dir: Path,
    unit: str,
    base_inputs: dict[str, Any],
    base_keys: dict[str, str],
    params: dict[str, dict[str, Any]],
    *,
    only: str | None = None,
    force: bool = False,
    progress: Callable[[StageOutcome], None] | None = None,
    executor: Executor | None = None,
) -> UnitResult:
    """Run ``stages`` for one unit, each once the stages it needs and wants have finished; a
    stage whose needs were skipped or failed is skipped too.

    ``base_keys`` key the unit's first stage (input file hashes) and every study stage (the
    keys of the session results it reads); with ``only`` every other stage must be cached.
    Cached stages are looked up here; the others are submitted to ``executor``
    (:func:`pipeline.engine.backends.workers`), the lowest-numbered ready one first, so with
    worker processes the stages that do not need each other run at the same time, and in this
    process (the default) they run one after the other in order. ``progress(outcome)`` is
    called as each stage finishes; the outcomes are returned in stage order.
    """
    executor = executor or InProcess()
    names = [s.name for s in stages]
    done: dict[str, StageOutcome] = {}  # every finished stage
    outcomes: dict[str, StageOutcome] = {}  # those that ran or were cached
    skipped: dict[str, str] = {}
    pending = list(stages)
    running: list[Future] = []

    def start(stage: Stage) -> StageOutcome | Future:
        wanted = [n for n in names if n in (*stage.needs, *stage.wants)]
        missing = [n for n in stage.needs if n in skipped]
        upstream = [n for n in wanted if n in outcomes]
        up_keys = {n: outcomes[n].key for n in upstream}
        if stage.level == "study" or not upstream:  # study stages read every session's results
            up_keys.update(base_keys)
        if missing:
            reason = f"needs {missing[0]}: {skipped[missing[0]]}"
            return StageOutcome(stage.name, unit, "skipped", reason=reason)
        if only is not None and stage.name != only:
            return run_stage(
                stage, unit_dir, unit, {}, params[stage.name], up_keys, cached_only=True
            )
        key = cache.stage_key(stage.name, params[stage.name], up_keys)
        found = _guarded(look_up, stage, unit_dir, unit, key, force=force)
        if found is not None:
            return found
        inputs = _Inputs(
            {
                **base_inputs,
                "folders": {n: outcomes[n].folder for n in upstream},
                "skipped": {n: skipped[n] for n in wanted if n in skipped},
            },
            {n: outcomes[n] for n in upstream},
        )
        return executor.submit(
            _guarded, _execute, stage, unit_dir, unit, inputs, params[stage.name], up_keys, key
        )

    def finish(outcome: StageOutcome) -> None:
        done[outcome.stage] = outcome
        if progress:
            progress(outcome)
        if outcome.status == "failed":
            skipped[outcome.stage] = "it failed"
        elif outcome.status == "skipped":
            skipped[outcome.stage] = outcome.reason
        else:
            outcomes[outcome.stage] = outcome

    while pending or running:
        ready = next((s for s in pending if _resolved(s, names, done)), None)
        if ready is not None:
            pending.remove(ready)
            started = start(ready)
            if isinstance(started, StageOutcome):
                finish(started)
            else:
                running.append(started)
        for future in finished(running, block=ready is None):
            finish(future.result())
    result = UnitResult(unit, [done[n] for n in names], unit_dir=unit_dir)
    result.error = next(
        (f"stage {o.stage}: {o.reason}" for o in result.outcomes if o.status == "failed"), ""
    )
    return result


def _resolved(stage: Stage, names: Sequence[str], done: Mapping[str, StageOutcome]) -> bool:
    """Whether every stage of ``names`` that ``stage`` needs or wants has finished."""
    return all(n in done for n in (*stage.needs, *stage.wants) if n in names)


def _guarded(call: Callable, stage: Stage, unit_dir: Path, unit: str, *args, **kwargs) -> Any:
    """``call(stage, unit_dir, unit, *args, **kwargs)`` (:func:`look_up` or :func:`_execute`),
    with an error as the stage's failed outcome: a
    :class:`JumplabError` by its sentence, anything else (a bug) as an internal error whose
    traceback goes to the run's log, so that the other stages and units go on."""
    try:
        return call(stage, unit_dir, unit, *args, **kwargs)
    except JumplabError as err:
        return StageOutcome(stage.name, unit, "failed", reason=str(err))
    except Exception as err:
        reason = f"internal error ({type(err).__name__}: {err}); see the log file"
        return StageOutcome(
            stage.name, unit, "failed", reason=reason, detail=traceback.format_exc()
        )


class _Inputs(Mapping):
    """A stage's inputs: the unit's base inputs and the results of the stages upstream, each
    read from its folder only when the stage asks for it (not at all when it is cached)."""

    def __init__(self, base: dict[str, Any], upstream: dict[str, StageOutcome]) -> None:
        self._base, self._upstream = base, upstream

    def __getitem__(self, name: str) -> Any:
        if name in self._upstream:
            return self._upstream[name].result
        return self._base[name]

    def __iter__(self):
        return iter({**self._base, **self._upstream})

    def __len__(self) -> int:
        return len({**self._base, **self._upstream})


def stored_results(unit_dir: Path, stages: Sequence[Stage]) -> dict[str, Any]:
    """The stored result of every stage of ``stages`` that has one in ``unit_dir``, by name
    (whatever its key: for reading a finished run's outputs). A result file that cannot be
    read is a :class:`JumplabError` naming it."""
    results: dict[str, Any] = {}
    for stage in stages:
        folder = unit_dir / stage.folder
        if not (folder / store.RESULT_FILE).is_file():
            continue
        results[stage.name] = store.load_result(folder)
    return results
