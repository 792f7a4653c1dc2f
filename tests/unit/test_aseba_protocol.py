"""The Aseba framing and the re-synchronising decoder (pure), and the link over pyserial's loop://."""

from __future__ import annotations

import struct
import threading

import numpy as np
import pytest

from opencsi.hardware.aseba import (
    MAX_PAYLOAD_BYTES,
    AsebaLink,
    Frame,
    FrameDecoder,
    Msg,
    decode_string,
    encode_frame,
    encode_string,
    encode_words,
    plausible_node_frame,
)


def variables(offset: int, values: list[int], source: int = 1) -> bytes:
    return encode_frame(Msg.VARIABLES, encode_words([offset, *values]), source=source)


def test_a_frame_is_length_source_type_then_little_endian_words() -> None:
    data = encode_frame(Msg.GET_VARIABLES, encode_words([1, 55, 2]))
    assert data == struct.pack("<HHH", 6, 0, 0xA00B) + struct.pack("<3H", 1, 55, 2)


def test_values_are_signed_16_bit_both_ways() -> None:
    frame = FrameDecoder().feed(variables(57, [-500, 32767, -32768]))[0]
    assert frame.words()[1:] == [-500, 32767, -32768]
    with pytest.raises(ValueError):
        encode_words([70000])


def test_strings_are_a_length_byte_then_utf8_without_padding() -> None:
    raw = encode_string("prox.ground.delta") + b"\x01"
    text, end = decode_string(raw, 0)
    assert text == "prox.ground.delta" and end == 18 and raw[end] == 1
    with pytest.raises(ValueError):
        decode_string(b"\x05ab", 0)


def test_a_frame_split_over_many_reads_is_decoded_once_complete() -> None:
    dec = FrameDecoder()
    data = variables(55, [900, 880])
    out: list[Frame] = []
    for i in range(len(data)):
        out += dec.feed(data[i : i + 1])
    assert len(out) == 1 and out[0].words() == [55, 900, 880]
    assert dec.dropped_bytes == 0


def test_garbage_before_a_frame_is_skipped_and_counted() -> None:
    dec = FrameDecoder()
    garbage = bytes([0xFF, 0x13, 0x77, 0x00, 0xAB])
    out = dec.feed(garbage + variables(55, [1, 2]) + variables(59, [3, 4]))
    assert [f.words() for f in out] == [[55, 1, 2], [59, 3, 4]]
    assert dec.dropped_bytes == len(garbage) and dec.resyncs == 1


def test_a_header_announcing_more_than_the_aseba_maximum_is_not_believed() -> None:
    assert not plausible_node_frame(MAX_PAYLOAD_BYTES + 2, Msg.VARIABLES)
    fake = struct.pack("<HHH", 60000, 1, Msg.VARIABLES)
    out = FrameDecoder().feed(fake + variables(55, [7, 8]))
    assert [f.words() for f in out] == [[55, 7, 8]]


def test_a_torn_frame_that_never_completes_is_dropped_after_it_goes_stale() -> None:
    dec = FrameDecoder(stale_s=0.1)
    torn = variables(55, [1, 2])[:7]  # header + 1 byte, the rest lost (a replug)
    assert dec.feed(torn, now_s=0.0) == []
    assert dec.feed(b"", now_s=0.05) == []  # still young: could be a slow serial line
    out = dec.feed(b"", now_s=0.2)
    out += dec.feed(variables(59, [5, 6]), now_s=0.25)
    assert [f.words() for f in out] == [[59, 5, 6]]
    assert dec.dropped_bytes == len(torn)


def test_a_validator_rejects_variables_outside_the_node_memory() -> None:
    dec = FrameDecoder(validate=lambda f: f.type != Msg.VARIABLES or f.words(signed=False)[0] < 100)
    out = dec.feed(variables(4000, [1]) + variables(55, [2]))
    assert [f.words() for f in out] == [[55, 2]]


def test_only_the_known_node_ids_are_accepted_once_set() -> None:
    dec = FrameDecoder(sources=[1])
    out = dec.feed(variables(55, [1], source=9) + variables(55, [2], source=1))
    assert [f.words() for f in out] == [[55, 2]]


def test_the_decoder_recovers_nearly_every_frame_from_a_stream_with_random_garbage() -> None:
    rng = np.random.default_rng(7)
    dec = FrameDecoder(validate=lambda f: f.type != Msg.VARIABLES or f.words(signed=False)[0] + 2 <= 600)
    sent, stream = [], bytearray()
    for i in range(300):
        if rng.random() < 0.3:
            stream += rng.integers(0, 256, int(rng.integers(1, 12)), dtype=np.uint8).tobytes()
        vals = [int(v) for v in rng.integers(-1000, 1000, 2)]
        sent.append([i % 500, *vals])
        stream += variables(i % 500, vals)
    got = []
    for k in range(0, len(stream), 64):  # arbitrary read sizes
        got += [f.words() for f in dec.feed(bytes(stream[k : k + 64]))]
    recovered = sum(1 for w in sent if w in got)
    assert recovered >= 0.95 * len(sent), f"only {recovered}/{len(sent)} frames recovered"
    assert dec.resyncs > 0


def test_frames_written_to_loop_url_come_back_through_the_link_reader() -> None:
    link = AsebaLink("loop://", timeout_s=0.5, keepalive_s=0)
    got: list[Frame] = []
    arrived = threading.Semaphore(0)

    def listen(frame: Frame) -> None:
        got.append(frame)
        arrived.release()

    link.add_listener(listen)
    try:
        link.send(Msg.VARIABLES, encode_words([57, -100, 100]))  # a node-shaped frame, source 0
        assert arrived.acquire(timeout=2.0)
        assert got[0].type == Msg.VARIABLES and got[0].words() == [57, -100, 100]
        link.send(Msg.GET_VARIABLES, encode_words([1, 55, 2]))  # a host frame: not for the host
        link.send(Msg.VARIABLES, encode_words([58, 1, 2]))  # read after it: its arrival marks the first
        assert arrived.acquire(timeout=2.0)
        assert [f.words() for f in got] == [[57, -100, 100], [58, 1, 2]] and link.decoder.dropped_bytes > 0
    finally:
        link.close()


def test_the_test_peer_is_built_on_the_pure_protocol_alone():
    import subprocess
    import sys

    code = (
        "import sys, opencsi.hardware.aseba_peer; "
        "print(sorted(m for m in sys.modules if m.startswith('opencsi.hardware.aseba.') or m == 'serial'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['opencsi.hardware.aseba.protocol']"
