"""Choosing the subject's body track among the bodies of a Kinect recording.

The tracker gives every body an id, and may give the subject a new id mid-session (after an
occlusion) while a bystander walks through. :func:`choose_chain` picks the subject's ids:
``"longest"`` (the stitched track present in most frames) or ``"nearest"`` (the body whose
median pelvis position is nearest an expected position), following a new id that starts where
the old one ended. :func:`resolve_ambiguous` fills the frames whose bodies lost their ids.
Positions in the collector are millimetres; distances and limits here are metres.
"""

from __future__ import annotations

import numpy as np

from pipeline.io.body_collect import FrameCollector

STITCH_BASE_M = 0.5
STITCH_SPEED_MPS = 3.0
"""A new body id continues the old body when its first pelvis position is within
``STITCH_BASE_M + STITCH_SPEED_MPS * gap_s`` of the old body's last one."""


def choose_chain(
    col: FrameCollector,
    time_s: np.ndarray,
    pelvis: int,
    subject: str,
    expected_m: np.ndarray | None,
) -> tuple[list[int], int | None]:
    """The body ids followed, in time order, and the seed id (None without bodies).

    ``subject`` is ``"longest"`` or ``"nearest"`` (the seed nearest ``expected_m``, the pelvis
    position in metres, depth-camera frame); ``pelvis`` is the PELVIS column of the joints.
    Ids are stitched within ``STITCH_BASE_M + STITCH_SPEED_MPS * gap_s``."""
    tracks: dict[int, list[int]] = {}
    for i, bodies in col.bodies.items():
        for body_id, *_ in bodies:
            tracks.setdefault(body_id, []).append(i)
    if not tracks:
        return [], None

    def pelvis_at(body_id: int, i: int) -> np.ndarray:
        for bid, pos, _, _ in col.bodies[i]:
            if bid == body_id:
                return pos[pelvis] / 1000.0
        raise AssertionError("body not in frame")

    def limit(gap_s: float) -> float:
        return STITCH_BASE_M + STITCH_SPEED_MPS * max(gap_s, 0.0)

    def grow(seed: int) -> list[int]:
        """The ids followed from ``seed``: new ids that start where the chain ended, and
        ids that ended where it starts (tracker re-identification)."""
        chain = [seed]
        while True:  # forward: a new id starting after the chain's end, where the body was
            last = tracks[chain[-1]][-1]
            p_last = pelvis_at(chain[-1], last)
            best = None
            for bid, idx in tracks.items():
                if bid in chain or idx[0] <= last:
                    continue
                d = np.linalg.norm(pelvis_at(bid, idx[0]) - p_last)
                if d <= limit(time_s[idx[0]] - time_s[last]) and (best is None or idx[0] < best[0]):
                    best = (idx[0], bid)
            if best is None:
                break
            chain.append(best[1])
        while True:  # backward: an id that ended before the chain's start, where it begins
            first = tracks[chain[0]][0]
            p_first = pelvis_at(chain[0], first)
            best = None
            for bid, idx in tracks.items():
                if bid in chain or idx[-1] >= first:
                    continue
                d = np.linalg.norm(pelvis_at(bid, idx[-1]) - p_first)
                if d <= limit(time_s[first] - time_s[idx[-1]]) and (
                    best is None or idx[-1] > best[0]
                ):
                    best = (idx[-1], bid)
            if best is None:
                break
            chain.insert(0, best[1])
        return chain

    if subject == "nearest":

        def dist(bid: int) -> float:
            pts = np.array([pelvis_at(bid, i) for i in tracks[bid]])
            return float(np.median(np.linalg.norm(pts - expected_m, axis=1)))

        seed = min(tracks, key=dist)
        return grow(seed), seed
    # longest: the stitched track present in most frames (a subject re-identified once
    # outlasts a bystander who is seen longer than either of the subject's ids)
    chains = {bid: grow(bid) for bid in tracks}

    def rank(bid: int) -> tuple[int, int, int]:
        frames = sum(len(tracks[b]) for b in chains[bid])
        return (-frames, tracks[chains[bid][0]][0], -len(tracks[bid]))

    seed = min(tracks, key=rank)
    chain = chains[seed]
    return chain, seed


def resolve_ambiguous(
    col: FrameCollector,
    track: dict[int, tuple[int, np.ndarray, np.ndarray, np.ndarray]],
    pelvis: int,
    expected: np.ndarray | None,
    time_s: np.ndarray,
) -> int:
    """Fill frames whose bodies lost their ids with the candidate nearest the subject's
    position in the closest resolved frame; refuse (leave empty) when two candidates are
    both plausible or none is. Returns the number refused.

    ``track`` maps a frame to the subject's (body id, positions mm (J, 3), orientations,
    confidence), filled in place; a frame counts as resolved when its body id is >= 0.
    ``expected`` (m) stands in when no frame is resolved."""
    refused = 0
    for i in sorted(col.ambiguous):
        known = np.array(sorted(k for k, body in track.items() if body[0] >= 0), dtype=np.int64)
        if len(known):
            j = known[np.argmin(np.abs(known - i))]
            ref_mm, gap_s = track[j][1][pelvis], abs(time_s[i] - time_s[j])
        elif expected is not None:
            ref_mm, gap_s = expected * 1000.0, 0.0
        else:
            refused += 1
            continue
        cands = col.ambiguous[i]
        d_m = np.array([np.linalg.norm(c[1][pelvis] - ref_mm) / 1000.0 for c in cands])
        lim = STITCH_BASE_M + STITCH_SPEED_MPS * gap_s
        inside = np.flatnonzero(d_m <= lim)
        if len(inside) != 1:
            refused += 1
            continue
        track[i] = cands[int(inside[0])]
    return refused
