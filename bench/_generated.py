"""A generated session written to a folder and run through the session chain: the setting of
the benchmarks that measure the pipeline against the generator's truth."""

from __future__ import annotations

import json
from pathlib import Path


def through_landings(spec, seed: int, tmp: Path):
    """(the :class:`~pipeline.synth.study.GeneratedSession` of ``spec``, the session chain's
    result up to the landings stage). The session is written under ``tmp`` with its subject.json
    beside it; a failed stage raises RuntimeError."""
    from pipeline.runner import run_session
    from pipeline.session import load_session
    from pipeline.synth.study import generate_session, write_session

    gen = generate_session(spec, seed=seed)
    sid = gen.subject.id
    folder = write_session(tmp / sid / spec.name, gen, mcap=False)
    (tmp / sid / "subject.json").write_text(json.dumps(gen.subject.manifest()), "utf-8")
    result = run_session(
        folder, tmp / "out", subject=load_session(folder).subject, until="landings"
    )
    if result.error:
        raise RuntimeError(result.error)
    return gen, result
