"""Rig protocol v2 codec: the shared test vectors, round trips, damaged frames, arbitrary bytes."""

import binascii
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.hil import protocol
from cosim.hil.protocol import FrameError, StreamDecoder, decode_datagram, encode

VECTORS = Path(__file__).resolve().parents[1] / "docs" / "rig_protocol_vectors.json"
TYPES = {name: kind for kind, name in protocol.TYPE_NAMES.items()}


def test_the_codec_reproduces_the_shared_vector_file():
    """docs/rig_protocol_vectors.json is exactly what the codec generates (regenerate with
    ``python -m cosim.hil.protocol docs/rig_protocol_vectors.json``, and say so in the commit)."""
    assert json.loads(VECTORS.read_text()) == protocol.test_vectors()


def test_vector_frames_decode_and_encode():
    vectors = json.loads(VECTORS.read_text())
    assert vectors["version"] == protocol.VERSION == 2
    for check in vectors["crc"]["checks"]:
        assert protocol.crc16(bytes.fromhex(check["hex"])) == int(check["crc"], 16)
        assert binascii.crc_hqx(bytes.fromhex(check["hex"]), 0xFFFF) == int(check["crc"], 16)
    for v in vectors["frames"]:
        raw = bytes.fromhex(v["hex"])
        frame = decode_datagram(raw)
        assert (frame.name, frame.session, frame.seq, frame.fields) == (v["type"], v["session"], v["seq"], v["fields"])
        assert encode(TYPES[v["type"]], v["session"], v["seq"], **v["fields"]) == raw
        assert len(raw) == vectors["frame_sizes"][v["type"]]
    for v in vectors["malformed_datagrams"]:
        with pytest.raises(FrameError) as info:
            decode_datagram(bytes.fromhex(v["hex"]))
        assert info.value.verdict == v["verdict"], v["name"]
    named = {v["name"]: v["hex"] for v in vectors["frames"]}
    for case in vectors["stream_cases"]:
        decoder = StreamDecoder()
        frames = decoder.feed(bytes.fromhex(case["hex"]))
        assert [encode(f.kind, f.session, f.seq, **f.fields).hex() for f in frames] == [named[n] for n in case["frames"]]
        assert decoder.crc_errors == case["crc_errors"]


def test_crc_is_ccitt_false():
    assert protocol.crc16(b"123456789") == 0x29B1


@given(
    session=st.integers(1, 0xFFFFFFFF),
    seq=st.integers(0, 0xFFFF),
    token=st.integers(0, 0xFFFFFFFF),
    status=st.integers(0, 0xFFFF),
    a=st.integers(-8192, 8191),
    b=st.integers(-8192, 8191),
    dac=st.integers(-2048, 2047),
    cmd_seq=st.integers(0, 0xFFFF),
    t=st.integers(0, 0xFFFFFFFF),
)
def test_telemetry_round_trip(session, seq, token, status, a, b, dac, cmd_seq, t):
    fields = dict(token=token, status=status, count_a=a, count_b=b, dac=dac, cmd_seq=cmd_seq, rig_time_us=t, foreign=0, rejected=7)
    raw = encode(protocol.TELEMETRY, session, seq, **fields)
    assert decode_datagram(raw) == protocol.Frame(protocol.TELEMETRY, session, seq, fields)
    assert StreamDecoder().feed(raw) == [decode_datagram(raw)]


def test_frames_split_across_reads_are_reassembled_on_a_stream_only():
    data = encode(protocol.COMMAND, 5, 1, flags=1, dac=100) + encode(protocol.SAMPLE, 5, 2, token=9)
    decoder = StreamDecoder()
    frames = [f for i in range(len(data)) for f in decoder.feed(data[i : i + 1])]
    assert [f.seq for f in frames] == [1, 2]
    with pytest.raises(FrameError, match="bad_length"):  # UDP: one frame per datagram, never two
        decode_datagram(data)


def test_encoding_refuses_missing_fields_and_unknown_types():
    with pytest.raises(ValueError, match="COMMAND needs the fields flags, dac"):
        encode(protocol.COMMAND, 1, 1, flags=1)
    with pytest.raises(ValueError, match="frame type"):
        encode(0x42, 1, 1)


def test_sequence_numbers_wrap():
    assert protocol.newer(0, 0xFFFF) and protocol.newer(5, 4) and not protocol.newer(4, 4)
    assert not protocol.newer(3, 4) and not protocol.newer(0x8004, 4) and protocol.newer(0x8003, 4)


def test_status_names_say_unknown_bits():
    assert protocol.status_names(0x0006) == "watchdog, rig fault"
    assert protocol.status_names(0x0101) == "enabled, unknown bits 0x0100"


def test_v1_telemetry_is_recognised():
    body = protocol.SYNC + bytes([0x81]) + bytes(14)
    v1 = body + protocol.crc16(body).to_bytes(2, "little")
    assert protocol.is_v1_telemetry(b"\x00" + v1) and not protocol.is_v1_telemetry(v1[:-1])


@settings(max_examples=300)
@given(noise=st.binary(max_size=300), seq=st.integers(0, 0xFFFF))
def test_survives_random_bytes(noise, seq):
    """Random bytes never crash either decoder, and a valid frame after them is recovered on a stream."""
    decoder = StreamDecoder()
    for frame in decoder.feed(noise):  # anything decoded from noise passed the CRC and has a known type
        assert frame.kind in protocol.PAYLOAD
    try:
        decode_datagram(noise)
    except FrameError as exc:
        assert exc.verdict in protocol.VERDICTS
    raw = encode(protocol.SAMPLE, 3, seq, token=seq)
    # noise may end in the start of a longer frame: three copies complete it and still hold one intact
    assert decode_datagram(raw) in decoder.feed(raw * 3)
