"""Read and validate the session's manifest, subject and recordings (docs/formats.md)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pipeline.stages.common import write_json

if TYPE_CHECKING:
    from pipeline.session import Session, Subject

TITLE = "Read and validate the recordings"
STREAMS = ("kinect", "insoles", "treadmill")


@dataclass(frozen=True)
class IngestResult:
    """The session as read (manifest, subject and streams, each on its own device clock), from
    ``source``: the folder as it was named, its absolute path and the subject.

    Stored (and sent between processes) as ``source`` alone, and read again from the folder
    when ``session`` is first asked for: the recordings are the inputs, which the stage's key
    hashes, so storing their parsed arrays would only keep a second copy of every input.
    """

    source: tuple[str, str, Subject]

    @classmethod
    def of(cls, session: Session) -> IngestResult:
        """The result of having read ``session``."""
        root = Path(session.root)
        result = cls((str(root), str(root.resolve()), session.subject))
        result.__dict__["session"] = session  # the cached_property's value
        return result

    @functools.cached_property
    def session(self) -> Session:
        """The session, read again by the path it was read with when that still leads to the
        folder (as in the run that stored it), else by its absolute path."""
        from pipeline.session import load_session

        root, absolute, subject = self.source
        folder = root if Path(root).resolve() == Path(absolute) else absolute
        return load_session(folder, subject=subject)

    def __getstate__(self) -> dict[str, Any]:
        return {"source": self.source}


RESULT = IngestResult


def run(inputs: dict, params: dict, out: Path) -> IngestResult:
    from pipeline.session import load_session

    session = load_session(inputs["session_dir"], subject=inputs.get("subject"))
    write_json(
        out / "ingest.json",
        {
            "session": session.id,
            "subject": session.subject.id,
            "condition": session.manifest.get("condition", "none"),
            "protocol": session.manifest.get("protocol", "mixed"),
            "streams": {name: _stream_summary(getattr(session, name)) for name in STREAMS},
        },
    )
    return IngestResult.of(session)


def _stream_summary(ts) -> dict[str, Any] | None:
    if ts is None:
        return None
    return {
        "samples": len(ts),
        "rate_hz": round(ts.rate_hz, 3),
        "start_s": ts.start_s,
        "duration_s": round(ts.duration_s, 3),
        "warnings": list(ts.info.get("warnings", [])),
    }
