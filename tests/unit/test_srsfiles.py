"""The srsLTE file reader: clean files, real 123.0 values, tears, TTI wrap, corrupted values, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from opencsi.formats.srsfiles import (
    CE_RECORD_FLOATS,
    assemble_csi,
    encode_ce,
    encode_else,
    encode_info,
    interpolate_bad,
    parse_ce,
    parse_else,
    parse_info,
    unwrap_tti,
)

L = CE_RECORD_FLOATS


def _csi(n_sf: int, n_sc: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.normal(size=(n_sf, 4, n_sc)) + 1j * rng.normal(size=(n_sf, 4, n_sc))).astype(np.complex64)


def _original_cleaner_count(buf: bytes) -> int:
    """The original tool's rule: a record counts when the previous 123.0 is exactly 11 floats back."""
    w = np.frombuffer(buf, "<f4")
    stops = np.flatnonzero(w == 123.0)
    return int(np.count_nonzero(np.diff(stops) == L)) + (1 if stops.size and stops[0] == L - 1 else 0)


def test_a_clean_file_parses_back_bit_exact():
    csi = _csi(20, 400)
    tti = np.arange(100, 120)
    rec = parse_ce(encode_ce(tti, csi))
    assert len(rec) == 20 * 400
    assert rec.report.clean
    m = assemble_csi(rec)
    np.testing.assert_array_equal(m.amplitude, np.abs(csi))
    np.testing.assert_array_equal(m.phase, np.angle(csi))
    np.testing.assert_array_equal(m.tti, tti)
    assert not m.repaired.any()


def test_records_holding_a_real_123_are_kept_where_the_original_cleaner_drops_them():
    # TTI 123 and subcarrier 123 both occur: 400 + 9 records hold a real 123.0
    csi = _csi(10, 400)
    tti = np.arange(118, 128)
    buf = encode_ce(tti, csi)
    rec = parse_ce(buf)
    assert len(rec) == 4000
    assert np.count_nonzero(rec.tti == 123) == 400
    assert np.count_nonzero(rec.sc == 123) == 10
    assert _original_cleaner_count(buf) < 4000 - 400
    m = assemble_csi(rec)
    np.testing.assert_array_equal(m.amplitude, np.abs(csi))


def test_the_original_cleaner_loses_about_0_35_percent_of_a_clean_file_and_we_lose_none():
    csi = _csi(1000, 400, seed=1)
    buf = encode_ce(np.arange(1000), csi)
    lost = 400_000 - _original_cleaner_count(buf)
    assert 0.003 < lost / 400_000 < 0.004  # docs/reference.md: 1399 of 400,000 (0.35 %)
    assert len(parse_ce(buf)) == 400_000


def test_tti_wrap_keeps_measurements_in_time_order():
    csi = _csi(6, 8)
    tti = np.arange(10237, 10243)  # 10237, 10238, 10239, 0, 1, 2 on disk
    m = assemble_csi(parse_ce(encode_ce(tti, csi)))
    np.testing.assert_array_equal(m.tti_unwrapped, tti)
    np.testing.assert_array_equal(m.tti, tti % 10240)
    assert m.report.n_tti_wraps == 1
    np.testing.assert_array_equal(m.amplitude, np.abs(csi))


def test_unwrap_puts_a_straggler_from_before_the_wrap_on_the_right_side():
    t, wraps = unwrap_tti(np.array([10238, 10239, 0, 10239, 1]))
    np.testing.assert_array_equal(t, [10238, 10239, 10240, 10239, 10241])
    assert wraps == 1


def test_a_torn_record_is_skipped_with_its_byte_offset_and_the_rest_resynchronise():
    csi = _csi(3, 20)
    words = np.frombuffer(encode_ce(np.arange(3), csi), "<u4")
    # record 25 loses its last 4 floats (a PHY thread's buffer ended mid-record)
    torn = np.concatenate([words[: 25 * L + 7], words[26 * L :]]).tobytes()
    rec = parse_ce(torn)
    assert len(rec) == 59
    assert rec.report.gaps.tolist() == [[25 * L * 4, 7 * 4]]
    assert "28 B at 1100" in str(rec.report)
    m = assemble_csi(rec)
    assert m.report.n_repaired == 1 and m.report.n_repaired_values == 4
    assert m.repaired[1, :, 5].all() and m.repaired.sum() == 4


def test_nan_and_inf_values_are_flagged_and_repaired_by_interpolation():
    n_sc = 50
    x = np.linspace(0, 1, n_sc)
    csi = np.tile((1 + x) * np.exp(1j * 2 * x), (2, 4, 1)).astype(np.complex64)
    words = np.frombuffer(encode_ce(np.arange(2), csi), "<f4").copy()
    words[10 * L + 2] = np.nan  # amplitude port 0, subcarrier 10
    words[30 * L + 5] = np.inf  # phase port 1, subcarrier 30
    rec = parse_ce(words.tobytes())
    assert rec.report.n_flagged == 2
    m = assemble_csi(rec)
    assert m.repaired[0, 0, 10] and m.repaired[0, 1, 30] and m.repaired.sum() == 2
    np.testing.assert_allclose(m.amplitude[0, 0, 10], np.abs(csi[0, 0, 10]), rtol=1e-3)
    np.testing.assert_allclose(m.phase[0, 1, 30], np.angle(csi[0, 1, 30]), atol=1e-3)


def test_a_measurement_with_too_many_missing_subcarriers_is_dropped_and_reported():
    csi = _csi(3, 100)
    words = np.frombuffer(encode_ce(np.arange(3), csi), "<u4")
    torn = np.concatenate([words[: 100 * L + 30 * L + 3], words[100 * L + 60 * L :]]).tobytes()
    m = assemble_csi(parse_ce(torn))
    assert len(m) == 2
    assert m.report.n_dropped_incomplete == 1
    assert m.report.dropped_tti.tolist() == [1]


@pytest.mark.parametrize(
    ("name", "buf"),
    [
        ("empty", b""),
        ("zeros", bytes(4096)),
        ("random bytes", np.random.default_rng(3).integers(0, 256, 44_000, dtype=np.uint8).tobytes()),
        ("NaN everywhere", np.full(1100, np.nan, "<f4").tobytes()),
        (
            "12-float records",
            np.tile(np.array([5, 1, 0.5, 0.1, 0.5, 0.1, 0.5, 0.1, 0.5, 0.1, 7, 123], "<f4"), 100).tobytes(),
        ),
    ],
)
def test_input_that_holds_no_ce_record_gives_zero_records_and_reports_every_byte(name, buf):
    rec = parse_ce(buf)
    assert len(rec) == 0
    n_words = len(buf) // 4
    assert rec.report.n_gap_bytes == n_words * 4
    assert rec.report.trailing_bytes == len(buf) - n_words * 4
    m = assemble_csi(rec)
    assert len(m) == 0


def test_a_file_cut_mid_float_reports_the_trailing_bytes():
    buf = encode_ce(np.arange(2), _csi(2, 5))
    rec = parse_ce(buf[:-6])
    assert len(rec) == 9
    assert rec.report.trailing_bytes == 2
    assert rec.report.gaps.tolist() == [[9 * 44, 9 * 4]]  # 9 whole floats of the cut record


def test_a_window_with_impossible_phase_is_no_record():
    row = np.array([1, 2, 0.5, 0.1, 0.5, 9.0, 0.5, 0.1, 0.5, 0.1, 123], "<f4")  # phase 9 rad
    rec = parse_ce(row.tobytes())
    assert len(rec) == 0 and rec.report.n_rejected_candidates == 1


def test_the_parser_reads_a_path(tmp_path):
    p = tmp_path / "ce.txt"
    p.write_bytes(encode_ce(np.arange(2), _csi(2, 4)))
    rec = parse_ce(p)
    assert len(rec) == 8 and rec.report.source == str(p)


def test_interpolation_is_linear_between_good_points_and_flat_beyond_the_ends():
    v = np.array([[0.0, 9, 2, 9, 9, 5, 9]])
    bad = np.array([[False, True, False, True, True, False, True]])
    np.testing.assert_allclose(interpolate_bad(v, bad), [[0, 1, 2, 3, 4, 5, 5]])


# ----------------------------------------------------------------------------------------- else, info
def _else_rows(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    m = rng.normal(-80, 5, size=(n, 21)).astype(np.float32)
    m[:, 0] = np.arange(n) % 10240
    m[:, 8] = 0.0
    m[:, 20] = np.nan
    return m


def test_else_and_info_files_round_trip():
    e = _else_rows(30)
    got = parse_else(encode_else(e))
    np.testing.assert_array_equal(got.values, e)
    assert got.report.clean
    info = np.tile(np.array([[1, 100, 4, 1, 0]], np.float32), (30, 1))
    info[:, 4] = np.arange(30)
    gi = parse_info(encode_info(info))
    np.testing.assert_array_equal(gi.values, info)
    np.testing.assert_array_equal(gi.tti, np.arange(30))


def test_a_torn_else_file_resynchronises_on_the_record_check():
    e = _else_rows(40, seed=2)
    w = np.frombuffer(encode_else(e), "<u4")
    torn = np.concatenate([w[: 10 * 21 + 5], w[11 * 21 :]]).tobytes()
    got = parse_else(torn)
    assert len(got) == 39
    np.testing.assert_array_equal(got.values[10:], e[11:])
    assert got.report.gaps.tolist() == [[10 * 21 * 4, 20]]


def test_a_torn_info_file_resynchronises():
    info = np.tile(np.array([[1, 100, 4, 1, 0]], np.float32), (20, 1))
    info[:, 4] = np.arange(20)
    w = np.frombuffer(encode_info(info), "<u4")
    got = parse_info(np.concatenate([w[:17], w[20:]]).tobytes())
    assert len(got) == 19
    assert got.report.n_gap_bytes == 8


# ------------------------------------------------------------------------------------ property test
def torn_recording(
    n_sf: int, n_sc: int, tti0: int, seed: int, tears: list[tuple[int, str, int, int]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A clean ce recording of ``n_sf`` subframes x ``n_sc`` subcarriers from TTI ``tti0``, torn: each tear
    ``(word position, "delete" | "insert", length in words, source word)`` deletes words there or inserts
    a fragment of the recording from ``source``. Returns (clean words, torn words, each torn word's
    origin in the clean words, -1 for an inserted one)."""
    words = np.frombuffer(encode_ce(np.arange(tti0, tti0 + n_sf), _csi(n_sf, n_sc, seed)), "<u4")
    # apply tears back to front on a list of (word, origin) so each output word knows where it came from
    out_w, out_o = words.copy(), np.arange(words.shape[0])
    for pos, kind, length, src in sorted(tears, reverse=True):
        pos = min(pos, out_w.shape[0])
        if kind == "delete":
            out_w = np.concatenate([out_w[:pos], out_w[pos + length :]])
            out_o = np.concatenate([out_o[:pos], out_o[pos + length :]])
        else:  # a fragment of some record written by another thread
            frag = words[src : src + length]
            out_w = np.concatenate([out_w[:pos], frag, out_w[pos:]])
            out_o = np.concatenate([out_o[:pos], np.full(frag.shape[0], -1), out_o[pos:]])
    return words, out_w, out_o


@st.composite
def torn_recordings(draw):
    n_sf = draw(st.integers(1, 5))
    n_sc = draw(st.sampled_from([1, 3, 17, 130]))
    tti0 = draw(st.sampled_from([0, 120, 10238]) | st.integers(0, 10239))
    seed = draw(st.integers(0, 2**32 - 1))
    n_words = n_sf * n_sc * L
    tears = draw(
        st.lists(
            st.tuples(
                st.integers(0, n_words),
                st.sampled_from(["delete", "insert"]),
                st.integers(1, 10),
                st.integers(0, n_words - 1),
            ),
            max_size=8,
        )
    )
    return torn_recording(n_sf, n_sc, tti0, seed, tears)


#: the case a random run once found (records TTI 120 intact, TTI 121 missing its first word, TTI 122
#: intact: a made-up TTI-123 record starts on record 120's STOP) and its relatives: the same tear with a
#: record before, after, at other subcarrier counts, and the TTI 123 that is real
TEAR_EXAMPLES = [
    (3, 1, 120, 0, [(L, "delete", 1, 0)]),
    (4, 1, 119, 0, [(2 * L, "delete", 1, 0)]),
    (4, 1, 120, 0, [(L, "delete", 1, 0)]),
    (3, 3, 120, 1, [(3 * L, "delete", 1, 0)]),
    (3, 1, 122, 2, [(L, "delete", 1, 0)]),
    (5, 1, 121, 3, [(L, "delete", 1, 0), (3 * L, "delete", 1, 0)]),
    (6, 1, 120, 4, [(L, "delete", 1, 0), (2 * L, "delete", 1, 0)]),
]


@pytest.mark.parametrize("case", TEAR_EXAMPLES)
def test_the_torn_first_word_between_two_intact_records_keeps_both_of_them(case):
    words, out_w, out_o = torn_recording(*case)
    parsed = parse_ce(out_w.tobytes())
    ref = np.frombuffer(words.tobytes(), "<f4").reshape(-1, L)
    torn = {pos // L for pos, _, _, _ in case[4]}
    intact_tti = sorted(int(ref[r, 0]) for r in range(ref.shape[0]) if r not in torn)
    kept = sorted(int(t) for t in parsed.tti if t != 123 or 123 in intact_tti)
    assert set(intact_tti) <= set(kept), (intact_tti, parsed.tti.tolist())


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(torn_recordings())
@example(torn_recording(*TEAR_EXAMPLES[0]))
def test_any_recording_torn_at_4_byte_aligned_places_parses_back_to_all_its_intact_records(rec):
    words, out_w, out_o = rec
    # intact: record r's 11 words stand in order, untouched, somewhere in the output
    starts = np.flatnonzero((out_o % L == 0) & (out_o >= 0))
    intact = {}
    for s in starts:
        if s + L <= out_o.shape[0] and np.array_equal(out_o[s : s + L], np.arange(out_o[s], out_o[s] + L)):
            intact[int(s) * 4] = int(out_o[s]) // L
    parsed = parse_ce(out_w.tobytes())
    at = {int(o): i for i, o in enumerate(parsed.offset)}
    missing = sorted(set(intact) - set(at))
    assert not missing, f"intact records at byte offsets {missing} were not parsed back"
    ref = np.frombuffer(words.tobytes(), "<f4").reshape(-1, L)
    for off, r in intact.items():
        i = at[off]
        assert parsed.tti[i] == ref[r, 0] and parsed.sc[i] == ref[r, 1]
        np.testing.assert_array_equal(parsed.amplitude[i], ref[r, 2:10:2])
        np.testing.assert_array_equal(parsed.phase[i], ref[r, 3:10:2])
    # every byte is either in a kept record or reported in a gap
    step = np.diff(parsed.offset) // 4
    covered = (int(np.minimum(step, L).sum()) + L) * 4 if len(parsed) else 0
    assert parsed.report.n_gap_bytes + covered == out_w.shape[0] * 4
    assert parsed.report.n_ambiguous == int(
        np.count_nonzero(np.concatenate(([False], step < L)) | np.concatenate((step < L, [False])))
    )
