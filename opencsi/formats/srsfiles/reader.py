"""The resynchronising reader of the three files: every well-formed record, with a byte-offset report
of what it kept, flagged and skipped (tears, garbage, a cut tail)."""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable

import numpy as np

from opencsi.core.door import check_input, memory_bytes
from opencsi.errors import FormatError
from opencsi.formats.srsfiles.layout import (
    CE_RECORD_FLOATS,
    ELSE_RECORD_FLOATS,
    INFO_FIELDS,
    INFO_RECORD_FLOATS,
    N_PORTS,
    TTI_MODULO,
)

log = logging.getLogger(__name__)

# How the reader works (one pass of numpy over the buffer, no Python loop per record):
#
# 1. Candidates. Every float equal to STOP (123.0) that has 10 floats before it ends a candidate record.
# 2. Structure. A candidate is kept when its TTI is an integer in [0, 10240), its SC_ID an integer in
#    [0, 1200), every amplitude is >= 0 or non-finite and every phase is in [-pi, pi] or non-finite. A
#    finite amplitude < 0 or phase outside [-pi, pi] cannot come from the UE, so such a window is
#    misaligned (a torn record, or a real 123.0 inside a record that is not a STOP). A non-finite value
#    (NaN, inf) in a well-formed record is a corrupted subcarrier: the record is kept and flagged.
# 3. Overlaps. Real records never share a word, except that in a torn stream one record's STOP can be
#    the next one's TTI (TTI 123) and no byte tells which of the two is intact, so that overlap is kept.
#    Candidates that overlap more are resolved per cluster of overlapping candidates by the largest
#    weight of non-overlapping records (weight 2 for a clean record, 1 for a flagged one); a candidate
#    that is in at least one best choice is kept, so a tie keeps both (counted as ambiguous). Clusters
#    only form around tears and real 123.0 values, so the small loop over clusters costs nothing on
#    clean files. Unlike the original cleaner (keep a record only when the previous STOP is exactly 10
#    floats earlier), a record holding a real 123.0 in TTI or SC_ID is kept.
# 4. Report. Every byte span that no kept record covers is reported with its offset and length.
#
# The ``else.txt`` and ``info.txt`` readers use the same steps with a structure check per record kind
# (they have no STOP float): aligned files take a fast path, torn ones resynchronise on the check.


CE_STOP_BITS = np.frombuffer(np.float32(123.0).tobytes(), dtype="<u4")[0]
#: the most subcarriers a 20 MHz LTE carrier has (100 PRB x 12); a larger SC_ID is not a record
MAX_SUBCARRIERS = 1200
#: phases come from atan2: [-pi, pi]; the tolerance covers float32 rounding of pi
_PI_TOL = np.float32(np.pi) * np.float32(1.0 + 1e-6)
_PI_BITS = np.uint32(np.frombuffer(_PI_TOL.tobytes(), dtype="<u4")[0])
_INF_BITS = np.uint32(0x7F800000)
_ABS_MASK = np.uint32(0x7FFFFFFF)
#: of two records sharing a STOP/TTI word, the one whose TTI is further from its neighbours' is dropped
#: when it is at least this many subframes further than the other's (neighbouring records are of the same
#: or the next subframe; a difference of one is a lost subframe, which either reading may explain)
TTI_CONTEXT_MIN = 2
#: the context of a pair sharing a word is the record next to it on each side (up to two places from a
#: member): a neighbour further away may have lost subframes in between, so its TTI says nothing
_CONTEXT_SEARCH = 2
#: at most this many byte spans are listed in a report's text (all are kept in the arrays)
_LIST_SPANS = 10


@dataclasses.dataclass
class ParseReport:
    """What a reader kept, repaired and dropped, with byte offsets into the source.

    Attributes:
        source: file name or description of the buffer.
        kind: ``"ce"``, ``"else"`` or ``"info"``.
        n_bytes: size of the input.
        n_records: records kept.
        n_flagged: kept records with at least one non-finite value (corrupted subcarriers).
        n_ambiguous: kept records that share words with another kept record (a STOP that may be a TTI, or
            two readings of a torn stretch that fit equally well); both are kept.
        n_rejected_candidates: STOP-terminated windows (ce) or aligned slots (else/info) that failed the
            structure check.
        n_dropped_overlaps: well-formed candidates dropped because they overlapped better records.
        trailing_bytes: bytes after the last whole float (a file cut mid-float); 0 when records were
            found off the 4-byte grid (``n_resynced``), whose gaps then run to the last byte.
        gaps: int64 ``[k, 2]`` (byte offset, length) of every span no kept record covers.
    """

    source: str
    kind: str
    n_bytes: int = 0
    n_records: int = 0
    n_flagged: int = 0
    n_ambiguous: int = 0
    n_rejected_candidates: int = 0
    n_dropped_overlaps: int = 0
    trailing_bytes: int = 0
    gaps: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    #: records found off the 4-byte grid of the file's start, after an insertion of a length that is
    #: not a multiple of 4 (ce only; their bytes are not in ``gaps``)
    n_resynced: int = 0

    @property
    def n_gap_bytes(self) -> int:
        """Bytes not covered by any kept record (torn fragments, garbage, a cut tail)."""
        return int(self.gaps[:, 1].sum()) if len(self.gaps) else 0

    @property
    def clean(self) -> bool:
        """True when every byte belongs to a kept, unflagged, unambiguous record."""
        return (
            self.n_gap_bytes == 0
            and self.n_flagged == 0
            and self.n_ambiguous == 0
            and self.trailing_bytes == 0
        )

    def summary(self) -> dict:
        """JSON-ready summary (the first few gaps listed with their offsets)."""
        return {
            "source": self.source,
            "kind": self.kind,
            "n_bytes": self.n_bytes,
            "n_records": self.n_records,
            "n_flagged": self.n_flagged,
            "n_ambiguous": self.n_ambiguous,
            "n_rejected_candidates": self.n_rejected_candidates,
            "n_dropped_overlaps": self.n_dropped_overlaps,
            "trailing_bytes": self.trailing_bytes,
            "n_resynced": self.n_resynced,
            "n_gaps": int(len(self.gaps)),
            "n_gap_bytes": self.n_gap_bytes,
            "first_gaps": [[int(o), int(n)] for o, n in self.gaps[:_LIST_SPANS]],
        }

    def __str__(self) -> str:
        s = f"{self.source}: {self.n_records} {self.kind} records kept from {self.n_bytes} bytes"
        parts = []
        if len(self.gaps):
            spans = ", ".join(f"{n} B at {o}" for o, n in self.gaps[:_LIST_SPANS])
            more = f" (+{len(self.gaps) - _LIST_SPANS} more)" if len(self.gaps) > _LIST_SPANS else ""
            parts.append(
                f"{self.n_gap_bytes} bytes in {len(self.gaps)} torn or unreadable span(s) skipped: "
                f"{spans}{more}"
            )
        if self.n_flagged:
            parts.append(f"{self.n_flagged} record(s) with NaN/inf values flagged")
        if self.n_ambiguous:
            parts.append(f"{self.n_ambiguous} ambiguous record(s) kept (they share words with another)")
        if self.n_dropped_overlaps:
            parts.append(f"{self.n_dropped_overlaps} overlapping candidate(s) dropped")
        if self.trailing_bytes:
            parts.append(f"{self.trailing_bytes} trailing byte(s) after the last whole float")
        if self.n_resynced:
            parts.append(f"{self.n_resynced} record(s) found off the 4-byte grid (resynchronised)")
        return s + ("; " + "; ".join(parts) if parts else "")


@dataclasses.dataclass
class CeRecords:
    """The records of one ``ce.txt``, in file order.

    Attributes:
        tti: int32 ``[n]`` TTI as recorded (0..10239).
        sc: int32 ``[n]`` subcarrier id.
        amplitude: float32 ``[n, 4]`` linear amplitude per port.
        phase: float32 ``[n, 4]`` phase per port, rad.
        flagged: bool ``[n, 4]`` the port's amplitude or phase is NaN/inf (a corrupted subcarrier).
        offset: int64 ``[n]`` byte offset of each record in the source.
        report: what was kept, flagged and dropped.
    """

    tti: np.ndarray
    sc: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    flagged: np.ndarray
    offset: np.ndarray
    report: ParseReport

    def __len__(self) -> int:
        return int(self.tti.shape[0])


Source = bytes | bytearray | memoryview | np.ndarray | str | os.PathLike


def _as_words(data: Source) -> tuple[np.ndarray, int, str]:
    """Little-endian uint32 words of the input, its byte length, and a name for messages."""
    words, n_bytes, name, _ = _as_words_and_bytes(data)
    return words, n_bytes, name


def _as_words_and_bytes(data: Source) -> tuple[np.ndarray, int, str, np.ndarray]:
    """:func:`_as_words` and the input's bytes (uint8, the trailing ones included)."""
    if isinstance(data, str | os.PathLike):
        path = os.fspath(data)
        mem = memory_bytes()
        cap = min(MAX_RECORDING_BYTES, mem // _MEMORY_SHARE) if mem else MAX_RECORDING_BYTES
        check_input(path, "srsLTE recording", max_bytes=cap)
        try:
            raw = np.fromfile(path, dtype=np.uint8)
        except OSError as exc:
            raise FormatError(f"{path}: cannot read ({exc})") from exc
        name = path
    elif isinstance(data, np.ndarray):
        raw = np.ascontiguousarray(data).view(np.uint8).reshape(-1)
        name = "<array>"
    else:
        raw = np.frombuffer(data, dtype=np.uint8)
        name = "<buffer>"
    n_bytes = int(raw.shape[0])
    n_words = n_bytes // 4
    words = raw[: n_words * 4].view("<u4")
    return words, n_bytes, name, raw


#: the largest recording file read: 1 GiB. A ce.txt holds 44 B a subcarrier a subframe, 400 subcarriers
#: a subframe (at most 1200) and a subframe a millisecond (docs/reference.md §1.1): 17.6 MB
#: (52.8 MB) a second of recording, so 1 GiB is a minute (20 s), far longer than a stop records
MAX_RECORDING_BYTES = 1 << 30
#: a recording is read whole; its parse holds about three more arrays of its size (candidate windows,
#: checks, records), so a file over a quarter of the machine's memory is refused before it is read
_MEMORY_SHARE = 4
#: rows per block of the structure check: small enough for the column passes to stay in cache
_CHECK_BLOCK = 16384


def _record_check_ce(
    rows: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Structure check of ce windows ``[m, 11]`` float32 (any strides), block by block.

    Returns:
        (well_formed [m] bool, flagged [m, 4] bool (the port holds NaN/inf), any_flagged [m] bool,
        tti [m] int32, sc [m] int32).
    """
    m = rows.shape[0]
    ok = np.empty(m, dtype=bool)
    tti = np.empty(m, dtype=np.int32)
    sc = np.empty(m, dtype=np.int32)
    quick = np.empty(m, dtype=bool)
    ru_all = rows.view(np.uint32)
    with np.errstate(invalid="ignore"):
        for a in range(0, m, _CHECK_BLOCK):
            b = min(a + _CHECK_BLOCK, m)
            r, ru = rows[a:b], ru_all[a:b]
            t, c = tti[a:b], sc[a:b]
            t[:] = r[:, 0]
            c[:] = r[:, 1]
            o = (t >= 0) & (t < TTI_MODULO) & (c >= 0) & (c < MAX_SUBCARRIERS)
            o &= t == r[:, 0]
            o &= c == r[:, 1]
            ok[a:b] = o
            # payload on the bits: amplitude bits below +inf's are finite and >= +0.0; a phase whose bits
            # without the sign are at most pi's is finite and in [-pi, pi]
            amp_max = np.maximum(np.maximum(ru[:, 2], ru[:, 4]), np.maximum(ru[:, 6], ru[:, 8]))
            ph_max = np.maximum(
                np.maximum(ru[:, 3] & _ABS_MASK, ru[:, 5] & _ABS_MASK),
                np.maximum(ru[:, 7] & _ABS_MASK, ru[:, 9] & _ABS_MASK),
            )
            quick[a:b] = (amp_max < _INF_BITS) & (ph_max <= _PI_BITS)
    flagged = np.zeros((m, N_PORTS), dtype=bool)
    any_flagged = np.zeros(m, dtype=bool)
    slow = np.flatnonzero(~quick & ok)
    if slow.shape[0]:
        amp = rows[slow][:, 2:10:2]
        ph = rows[slow][:, 3:10:2]
        amp_ok = (amp >= 0) & (amp < np.inf)
        ph_ok = np.abs(ph) <= _PI_TOL
        # a finite value out of range: a misaligned window. NaN/inf: a corrupted subcarrier, flagged.
        impossible = ((~amp_ok & np.isfinite(amp)) | (~ph_ok & np.isfinite(ph))).any(axis=1)
        ok[slow[impossible]] = False
        fl = ~(amp_ok & ph_ok)
        fl[impossible] = False
        flagged[slow] = fl
        any_flagged[slow] = fl.any(axis=1)
    return ok, flagged, any_flagged, tti, sc


def _resolve_overlaps(
    starts: np.ndarray,
    weight: np.ndarray,
    min_gap: int,
    *,
    keep_ties: bool = True,
    step: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Choose among candidate records (sorted ``starts`` in words) those in a best non-overlapping set.

    Two candidates conflict when their starts are less than ``min_gap`` words apart. Within each cluster
    of conflicting candidates, the choices of pairwise non-conflicting candidates of the largest total
    ``weight`` (integers) are the best ones. With ``keep_ties`` a candidate is kept when it belongs to at
    least one best choice (ties keep every contender); without, one best choice is kept, preferring
    later candidates (a torn record leaves its head before the next intact record, so of two equal
    readings the later one is the intact record). Returns (keep [m] bool, in_cluster [m] bool).
    """
    m = starts.shape[0]
    keep = np.ones(m, dtype=bool)
    if m < 2:
        return keep, np.zeros(m, dtype=bool)
    close = (np.diff(starts) if step is None else step) < min_gap  # [m-1] i conflicts with i+1
    in_cluster = np.zeros(m, dtype=bool)
    in_cluster[:-1] |= close
    in_cluster[1:] |= close
    if not close.any():
        return keep, in_cluster
    # cluster boundaries: runs of True in `close`
    edges = np.flatnonzero(np.diff(np.concatenate(([0], close.astype(np.int8), [0]))))
    for a, b in zip(edges[0::2], edges[1::2] + 1, strict=True):  # candidates a..b-1 (b exclusive)
        s = starts[a:b]
        w = weight[a:b].astype(np.int64)
        n = b - a
        # p[i]: number of candidates j < i that do not conflict with i (they are a prefix: 0..p[i]-1)
        p = np.searchsorted(s, s - min_gap, side="right")
        # q[i]: first candidate j > i that does not conflict with i
        q = np.searchsorted(s, s + min_gap, side="left")
        fwd = np.zeros(n + 1, dtype=np.int64)  # fwd[k]: best weight using candidates 0..k-1
        for i in range(n):
            fwd[i + 1] = max(fwd[i], w[i] + fwd[p[i]])
        bwd = np.zeros(n + 1, dtype=np.int64)  # bwd[k]: best weight using candidates k..n-1
        for i in range(n - 1, -1, -1):
            bwd[i] = max(bwd[i + 1], w[i] + bwd[q[i]])
        best = fwd[n]
        if keep_ties:
            keep[a:b] = (w + fwd[p] + bwd[q]) == best
            continue
        sel = np.zeros(n, dtype=bool)
        acc, i = 0, n - 1
        while i >= 0:  # invariant: acc + fwd[i + 1] == best
            if acc + w[i] + fwd[p[i]] == best:
                sel[i] = True
                acc += w[i]
                i = p[i] - 1
            else:
                i -= 1
        keep[a:b] = sel
    return keep, in_cluster


def _gaps(starts_w: np.ndarray, length_w: int, n_words: int, step: np.ndarray | None = None) -> np.ndarray:
    """Byte spans ``[k, 2]`` (offset, length) that no record of ``length_w`` words at ``starts_w`` covers.

    ``starts_w`` is sorted and every record has the same length, so their ends are sorted too.
    ``step`` may pass ``np.diff(starts_w)`` when it is at hand.
    """
    if starts_w.shape[0] == 0:
        return np.array([[0, n_words * 4]], dtype=np.int64) if n_words else np.zeros((0, 2), np.int64)
    if step is None:
        step = np.diff(starts_w)
    inner = np.flatnonzero(step > length_w)  # a gap after record i
    g_start = [np.array([0]), starts_w[inner] + length_w, np.array([starts_w[-1] + length_w])]
    g_len = [np.array([starts_w[0]]), step[inner] - length_w, np.array([n_words - starts_w[-1] - length_w])]
    g_start, g_len = np.concatenate(g_start), np.concatenate(g_len)
    sel = g_len > 0
    return np.stack([g_start[sel] * 4, g_len[sel] * 4], axis=1).astype(np.int64)


def parse_ce(data: Source, *, source: str | None = None, resync: bool = True) -> CeRecords:
    """Read a ``ce.txt`` (bytes, buffer or path): every well-formed record, resynchronised after tears.

    Records are looked for on the 4-byte grid of the file's start; with ``resync`` every gap that could
    hold a record (44 bytes or more) is then searched at the three other byte offsets too, so that the
    records after an insertion of a length that is not a multiple of 4 are found again (only files
    with such gaps pay for it: a clean file takes the fast path).

    Returns:
        The records in file order and a :class:`ParseReport`. A file with no record at all returns
        zero records; the report says why (its whole length is one gap). ``amplitude`` and ``phase``
        may be read-only views into the input buffer.
    """
    words, n_bytes, name, raw = _as_words_and_bytes(data)
    source = source or name
    n_words = words.shape[0]
    f32 = words.view("<f4")
    L = CE_RECORD_FLOATS
    n_rejected = n_dropped = n_amb = 0
    grid = None
    if n_words and n_words % L == 0 and np.all(words[L - 1 :: L] == CE_STOP_BITS):
        # fast path: a STOP on every 11th float. Every window off this grid overlaps two grid records
        # and so can never beat them; the grid is the answer if all its records pass the check.
        rows = f32.reshape(-1, L)
        ok, flagged, any_flag, tti, sc = _record_check_ce(rows)
        if ok.all():
            grid = np.arange(0, n_words, L, dtype=np.int64)
    if grid is not None:
        starts = grid
    else:
        ends = np.flatnonzero(words == CE_STOP_BITS)
        ends = ends[np.searchsorted(ends, L - 1) :]  # a STOP needs 10 floats before it (a view)
        m = ends.shape[0]
        win = np.lib.stride_tricks.as_strided(
            f32, shape=(max(n_words - L + 1, 0), L), strides=(4, 4), writeable=False
        )
        rows = win[ends - (L - 1)]  # every candidate window, gathered once
        ok, flagged, any_flag, tti, sc = _record_check_ce(rows)
        n_rejected = int(m - np.count_nonzero(ok))
        idx = np.flatnonzero(ok)  # rows that pass, in file order
        starts = ends[idx] - (L - 1)
        step = np.diff(starts)
        # conflict: starts less than 10 words apart (a shared STOP/TTI word at distance 10 is allowed)
        keep, _ = _resolve_overlaps(starts, 2 - any_flag[idx].astype(np.int8), L - 1, step=step)
        # a STOP shared with the next record's TTI: keep both unless one's TTI is out of context
        shared = step == L - 1
        if shared.any():
            keep &= _tti_in_context(tti[idx], keep, shared)
        n_dropped = int(keep.shape[0] - np.count_nonzero(keep))
        if n_dropped:
            idx, starts = idx[keep], starts[keep]
            step = np.diff(starts)
        if idx.shape[0] != m:
            rows = _compact(rows, idx)
            flagged, any_flag, tti, sc = flagged[idx], any_flag[idx], tti[idx], sc[idx]
        overlap = step < L  # kept records that share words: the bytes cannot tell which
        if overlap.any():
            n_amb = int(
                np.count_nonzero(np.concatenate(([False], overlap)) | np.concatenate((overlap, [False])))
            )
    report = ParseReport(
        source=source,
        kind="ce",
        n_bytes=n_bytes,
        n_records=int(rows.shape[0]),
        n_flagged=int(np.count_nonzero(any_flag)),
        n_ambiguous=n_amb,
        n_rejected_candidates=n_rejected,
        n_dropped_overlaps=n_dropped,
        trailing_bytes=n_bytes - n_words * 4,
        gaps=np.zeros((0, 2), np.int64) if grid is not None else _gaps(starts, L, n_words, step),
    )
    out = CeRecords(
        tti=tti,
        sc=sc,
        amplitude=rows[:, 2:10:2],
        phase=rows[:, 3:10:2],
        flagged=flagged,
        offset=starts * 4,
        report=report,
    )
    if resync and grid is None:
        out = _resync_ce(out, raw, n_words)
    if not out.report.clean:
        log.info("%s", out.report)
    return out


def _resync_ce(rec: CeRecords, raw: np.ndarray, n_words: int) -> CeRecords:
    """``rec`` with the records found in its gaps at byte offsets 1, 2 and 3 off the file's grid.

    Each gap of 44 bytes or more (the last one to the file's last byte) is read again from 1, 2 and 3
    bytes past its start by the grid reader; candidates of different offsets that overlap are settled
    as the grid reader settles its own (the larger weight of non-overlapping records wins, ties keep
    both). The gaps are then recounted in bytes over the whole file."""
    L = CE_RECORD_FLOATS * 4
    rep = rec.report
    gaps = rep.gaps
    n_bytes = raw.shape[0]
    if len(gaps):
        ends = gaps[:, 0] + gaps[:, 1]
        ends = np.where(ends == n_words * 4, n_bytes, ends)
    else:
        ends = np.zeros(0, np.int64)
    wide = np.flatnonzero(ends - gaps[:, 0] >= L + 1) if len(gaps) else np.zeros(0, np.int64)
    found: list[tuple[np.ndarray, CeRecords]] = []
    for shift in (1, 2, 3):
        # every wide gap, read from ``shift`` bytes past its start, in one buffer for one call of the
        # grid reader; a separator of words no record can hold keeps windows from spanning two gaps
        pieces, where = [], []
        at = 0
        for g in wide:
            g0, g1 = int(gaps[g, 0]) + shift, int(ends[g])
            n = (g1 - g0) // 4 * 4
            if n < L:
                continue
            pieces += [raw[g0 : g0 + n], _SEPARATOR]
            where.append((at, g0))
            at += n + _SEPARATOR.shape[0]
        if not pieces:
            continue
        r = parse_ce(np.concatenate(pieces), resync=False)
        if len(r):
            at_buf = np.array([w[0] for w in where], np.int64)
            at_file = np.array([w[1] for w in where], np.int64)
            k = np.searchsorted(at_buf, r.offset, side="right") - 1
            found.append((r.offset - at_buf[k] + at_file[k], r))
    if not found:
        return rec
    offset = np.concatenate([o for o, _ in found])
    order = np.argsort(offset, kind="stable")
    offset = offset[order]
    flagged = np.concatenate([r.flagged for _, r in found])[order]
    weight = 2 - flagged.any(axis=1).astype(np.int8)
    keep, _ = _resolve_overlaps(offset, weight, L)
    pick = order[keep]

    def cat(field: str) -> np.ndarray:
        new = np.concatenate([getattr(r, field) for _, r in found])[pick]
        return np.concatenate([getattr(rec, field), new])

    all_offset = np.concatenate([rec.offset, offset[keep]])
    final = np.argsort(all_offset, kind="stable")
    all_offset = all_offset[final]
    fields = {k: cat(k)[final] for k in ("tti", "sc", "amplitude", "phase", "flagged")}
    n_new = int(np.count_nonzero(keep))
    report = dataclasses.replace(
        rep,
        n_records=rep.n_records + n_new,
        n_flagged=int(np.count_nonzero(fields["flagged"].any(axis=1))),
        n_resynced=n_new,
        trailing_bytes=0,
        gaps=_byte_gaps(all_offset, L, n_bytes),
    )
    return CeRecords(offset=all_offset, report=report, **fields)


#: 11 words of -5.0 between the pieces of :func:`_resync_ce`: a negative TTI, a negative amplitude and a
#: phase beyond pi, so a window holding any of them fails the structure check
_SEPARATOR = np.full(CE_RECORD_FLOATS, -5.0, dtype="<f4").view(np.uint8)


def _byte_gaps(starts_b: np.ndarray, length_b: int, n_bytes: int) -> np.ndarray:
    """Byte spans ``[k, 2]`` (offset, length) of ``[0, n_bytes)`` that no record of ``length_b`` bytes at
    the sorted byte offsets ``starts_b`` covers."""
    if starts_b.shape[0] == 0:
        return np.array([[0, n_bytes]], dtype=np.int64) if n_bytes else np.zeros((0, 2), np.int64)
    reach = np.maximum.accumulate(starts_b + length_b)  # records may overlap (a shared word)
    g_start = np.concatenate(([0], reach))
    g_end = np.concatenate((starts_b, [n_bytes]))
    sel = g_end > g_start
    return np.stack([g_start[sel], g_end[sel] - g_start[sel]], axis=1).astype(np.int64)


def _compact(rows: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``rows[idx]`` for sorted unique ``idx``, moved in place block by block (no second big array).

    Safe because ``idx[j] >= j``: a block reads only rows at or after the ones it overwrites.
    """
    n = idx.shape[0]
    for a in range(0, n, _CHECK_BLOCK):
        b = min(a + _CHECK_BLOCK, n)
        rows[a:b] = rows[idx[a:b]]
    return rows[:n]


def _tti_circular_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.abs(a.astype(np.int64) - b.astype(np.int64)) % TTI_MODULO
    return np.minimum(d, TTI_MODULO - d)


def _tti_in_context(tti: np.ndarray, keep: np.ndarray, shared: np.ndarray) -> np.ndarray:
    """Settle pairs of records that share a word (``shared[i]``: record i's STOP is record i+1's TTI).

    Each member's TTI is compared with the TTIs of the kept records right before and after the pair that
    share nothing (:data:`_CONTEXT_SEARCH`; circular distance, the smaller of the two; none when both
    neighbours are themselves suspects). The member further from its context is dropped
    when it is at least :data:`TTI_CONTEXT_MIN` subframes further than the other: a tear that removes one
    word makes up a record from the STOP before it, and that record's TTI (123) rarely fits. Closer than
    that the bytes cannot tell (records TTI 122 and TTI 124 with 123's first word torn away read the same
    as a record 122 that lost its STOP before an intact 123; a lost subframe between 120 and 122 puts
    both readings one subframe from their context), so both are kept and counted ambiguous: an intact
    record is never dropped for its neighbour's tear. Returns keep [n] bool.
    """
    n = tti.shape[0]
    i = np.flatnonzero(shared)
    cand = np.unique(np.concatenate((i, i + 1)))  # the suspects, sorted
    bad = np.zeros(n, dtype=bool)  # suspects and dropped records are no context
    bad[cand] = True
    bad[~keep] = True
    big = TTI_MODULO
    dp = np.full(cand.shape[0], big, dtype=np.int64)
    dq = np.full(cand.shape[0], big, dtype=np.int64)
    found_p = np.zeros(cand.shape[0], dtype=bool)
    found_q = np.zeros(cand.shape[0], dtype=bool)
    for k in range(1, _CONTEXT_SEARCH + 1):  # the context record next to the pair on each side
        j = cand - k
        okp = ~found_p & (j >= 0)
        okp[okp] = ~bad[j[okp]]
        dp[okp] = _tti_circular_distance(tti[cand[okp]], tti[j[okp]])
        found_p |= okp
        j = cand + k
        okq = ~found_q & (j < n)
        okq[okq] = ~bad[j[okq]]
        dq[okq] = _tti_circular_distance(tti[cand[okq]], tti[j[okq]])
        found_q |= okq
    dist = np.full(n, big, dtype=np.int64)
    dist[cand] = np.minimum(dp, dq)
    i = np.flatnonzero(shared)
    a, b = dist[i], dist[i + 1]
    out = np.ones(n, dtype=bool)
    out[i[(a - b >= TTI_CONTEXT_MIN) & (a < big)]] = False
    out[i[(b - a >= TTI_CONTEXT_MIN) & (b < big)] + 1] = False
    return out


# ------------------------------------------------------------------------------- else.txt / info.txt
def _is_int_in(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (x >= lo) & (x < hi) & (x == np.floor(x))


def _check_else(rows: np.ndarray) -> np.ndarray:
    """else.txt record check ``[m, 21]`` -> bool [m]: integer TTI, finite dB/dBm values within 10^4 (CFO
    and SYNC_ERROR may be NaN), not all zero."""
    ok = _is_int_in(rows[:, 0], 0, TTI_MODULO)
    vals = rows[:, 1:19]
    ok &= (np.abs(vals) < 1e4).all(axis=1)  # dB and dBm: finite and within +-10^4
    ok &= (vals != 0).any(axis=1)  # a run of zeros (a zero-filled file) is no measurement
    return ok


#: LTE bandwidths in PRB (TS 36.101)
_NOF_PRB = np.array([6, 15, 25, 50, 75, 100], dtype=np.float32)


def _check_info(rows: np.ndarray) -> np.ndarray:
    """info.txt record check ``[m, 5]`` -> bool [m]: PCI 0..503, NOF_PRB an LTE bandwidth, 1/2/4 ports,
    1..4 Rx antennas, integer TTI."""
    ok = _is_int_in(rows[:, 0], 0, 504)
    ok &= np.isin(rows[:, 1], _NOF_PRB)
    ok &= np.isin(rows[:, 2], np.array([1, 2, 4], np.float32))
    ok &= _is_int_in(rows[:, 3], 1, 5)
    ok &= _is_int_in(rows[:, 4], 0, TTI_MODULO)
    return ok


@dataclasses.dataclass
class FixedRecords:
    """The records of one ``else.txt`` or ``info.txt`` in file order.

    Attributes:
        values: float32 ``[n, 21]`` (else, columns :data:`ELSE_FIELDS`) or ``[n, 5]`` (info,
            :data:`INFO_FIELDS`).
        offset: int64 ``[n]`` byte offset of each record.
        report: what was kept and skipped.
    """

    values: np.ndarray
    offset: np.ndarray
    report: ParseReport

    def __len__(self) -> int:
        return int(self.values.shape[0])

    @property
    def tti(self) -> np.ndarray:
        """int32 ``[n]`` TTI column."""
        col = 0 if self.report.kind == "else" else INFO_FIELDS.index("TTI")
        return self.values[:, col].astype(np.int32)


def _parse_fixed(
    data: Source,
    kind: str,
    n_floats: int,
    check: Callable[[np.ndarray], np.ndarray],
    tti_col: int,
    source: str | None,
) -> FixedRecords:
    words, n_bytes, name = _as_words(data)
    source = source or name
    n_words = words.shape[0]
    f32 = words.view("<f4")
    n_full = n_words // n_floats
    aligned = f32[: n_full * n_floats].reshape(n_full, n_floats)
    ok_aligned = check(aligned)
    if n_words == n_full * n_floats and ok_aligned.all():  # fast path: an untorn file
        starts = np.arange(n_full, dtype=np.int64) * n_floats
        rows = aligned
        n_rejected = n_dropped = 0
    else:
        # every word position as a possible record start: structure check on a strided view
        m = n_words - n_floats + 1
        if m <= 0:
            starts = np.zeros(0, np.int64)
        else:
            win = np.lib.stride_tricks.as_strided(f32, shape=(m, n_floats), strides=(4, 4), writeable=False)
            starts = np.flatnonzero(check(win)).astype(np.int64)
        # weight: 1, plus 1 for each neighbour record (directly before or after) whose TTI follows on
        # (1..8 subframes); made-up windows rarely continue the TTI sequence
        tti = f32[starts + tti_col]
        j = np.searchsorted(starts, starts + n_floats)
        jj = np.minimum(j, max(starts.shape[0] - 1, 0))
        has_next = (j < starts.shape[0]) & (starts[jj] == starts + n_floats)
        step = (tti[jj] - tti) % TTI_MODULO if starts.shape[0] else tti
        linked = has_next & (step >= 1) & (step <= 8)
        weight = 1 + linked.astype(np.int64)
        weight[jj[linked]] += 1
        keep, _ = _resolve_overlaps(starts, weight, n_floats, keep_ties=False)
        n_dropped = int(np.count_nonzero(~keep))
        starts = starts[keep]
        rows = f32[starts[:, None] + np.arange(n_floats)]
        n_rejected = int(np.count_nonzero(~ok_aligned))
    report = ParseReport(
        source=source,
        kind=kind,
        n_bytes=n_bytes,
        n_records=int(rows.shape[0]),
        n_rejected_candidates=n_rejected,
        n_dropped_overlaps=n_dropped,
        trailing_bytes=n_bytes - n_words * 4,
        gaps=_gaps(starts, n_floats, n_words),
    )
    if not report.clean:
        log.info("%s", report)
    return FixedRecords(values=np.array(rows, dtype=np.float32), offset=starts * 4, report=report)


def parse_else(data: Source, *, source: str | None = None) -> FixedRecords:
    """Read an ``else.txt`` (bytes, buffer or path), resynchronising on the record check after tears."""
    return _parse_fixed(data, "else", ELSE_RECORD_FLOATS, _check_else, 0, source)


def parse_info(data: Source, *, source: str | None = None) -> FixedRecords:
    """Read an ``info.txt`` (bytes, buffer or path), resynchronising on the record check after tears."""
    return _parse_fixed(data, "info", INFO_RECORD_FLOATS, _check_info, INFO_FIELDS.index("TTI"), source)
