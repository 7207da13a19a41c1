"""Rig protocol codec: round trips, damaged frames, arbitrary bytes."""
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.hil import protocol
from cosim.hil.protocol import Decoder, Telemetry


def test_crc_is_ccitt_false():
    assert protocol.crc16(b"123456789") == 0x29B1


@given(seq=st.integers(0, 0xFFFF), status=st.integers(0, 0xFFFF), a=st.integers(-8192, 8191),
       b=st.integers(-8192, 8191), dac=st.integers(-2048, 2047), t=st.integers(0, 0xFFFFFFFF))
def test_telemetry_round_trip(seq, status, a, b, dac, t):
    tel = Telemetry(seq, status, a, b, dac, t)
    frames = Decoder().feed(protocol.telemetry(tel))
    assert [protocol.as_telemetry(f) for f in frames] == [tel]


@given(seq=st.integers(0, 0xFFFF), enabled=st.booleans(), dac=st.integers(-2048, 2047))
def test_command_and_sample_round_trip(seq, enabled, dac):
    frames = Decoder().feed(protocol.command(seq, enabled, dac) + protocol.sample(seq ^ 1))
    assert frames == [protocol.Frame(protocol.COMMAND, seq, (int(enabled), dac)),
                      protocol.Frame(protocol.SAMPLE, seq ^ 1, ())]


def test_frames_split_across_reads_are_reassembled():
    data = protocol.command(1, True, 100) + protocol.telemetry(Telemetry(2, 1, 3, 4, 5, 6))
    decoder = Decoder()
    frames = [f for i in range(len(data)) for f in decoder.feed(data[i:i + 1])]
    assert [f.seq for f in frames] == [1, 2]


def test_truncated_and_corrupted_frames_are_rejected():
    good = protocol.telemetry(Telemetry(9, 0, 1, 2, 3, 4))
    decoder = Decoder()
    assert decoder.feed(good[:-1]) == []                       # truncated: nothing yet
    corrupted = bytearray(good)
    corrupted[7] ^= 0x40
    decoder = Decoder()
    assert decoder.feed(bytes(corrupted)) == [] and decoder.crc_errors == 1
    # a good frame right after a damaged one is still found
    assert [f.seq for f in decoder.feed(good)] == [9]


def test_invalid_values_are_refused_on_encoding():
    with pytest.raises(ValueError, match="DAC"):
        protocol.command(1, True, 4000)
    with pytest.raises(ValueError, match="frame type"):
        protocol.encode(0x42, 1)


@settings(max_examples=300)
@given(noise=st.binary(max_size=300), seq=st.integers(0, 0xFFFF))
def test_survives_random_bytes(noise, seq):
    """Random bytes never crash the decoder, and a valid frame after them is recovered."""
    decoder = Decoder()
    junk = decoder.feed(noise)
    for frame in junk:                      # anything decoded from noise passed the CRC and has a known type
        assert frame.kind in (protocol.SAMPLE, protocol.COMMAND, protocol.TELEMETRY)
    tel = Telemetry(seq, 0, 10, -10, 0, 0)
    frames = decoder.feed(protocol.telemetry(tel))
    assert protocol.as_telemetry(frames[-1]) == tel
