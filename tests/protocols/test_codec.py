"""The Python codecs (cantools on the DBC, and the fast tick-loop codec) against the
shared vectors that the C codec is tested against too."""

import random

import numpy as np
import pytest

import protocols
from protocols.codec import MessageCodec


def _vectors():
    out = []
    for line in (protocols.VECTORS_DIR / "frames.txt").read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        msg, hexbytes, *kv = line.split()
        out.append((msg, bytes.fromhex(hexbytes), {k: float(v) for k, v in
                                                   (x.split("=") for x in kv)}))
    return out


VECTORS = _vectors()


def test_every_message_has_vectors():
    assert {m.name for m in protocols.load_db().messages} <= {v[0] for v in VECTORS}


@pytest.mark.parametrize("msg,data,values", VECTORS)
def test_cantools_matches_vectors(msg, data, values):
    db = protocols.load_db()
    assert db.encode_message(msg, values) == data
    decoded = db.decode_message(msg, data, decode_choices=False)
    m = db.get_message_by_name(msg)
    for s in m.signals:
        assert decoded[s.name] == pytest.approx(values[s.name], abs=s.scale / 2)


@pytest.mark.parametrize("msg,data,values", VECTORS)
def test_fast_codec_matches_vectors(msg, data, values):
    c = MessageCodec(msg)
    assert c.encode(values) == data
    for name, v in c.decode(data).items():
        assert v == pytest.approx(values[name], abs=c.signal(name).scale / 2)


@pytest.mark.parametrize("msg", [m.name for m in protocols.load_db().messages])
def test_fast_codec_agrees_with_cantools_on_random_frames(msg):
    rng = random.Random(1234)
    db = protocols.load_db()
    c = MessageCodec(msg)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(8))
        ref = db.decode_message(msg, data, decode_choices=False, scaling=True)
        got = c.decode(data)
        for k, v in ref.items():
            assert got[k] == pytest.approx(v, rel=1e-12, abs=1e-15)
        # re-encoding keeps every signal bit (unused bits become 0); a protected message
        # gets its CRC computed, whatever the random frame carried
        mine = c.encode(got)
        if c.e2e is not None:
            got["crc"] = mine[c.e2e.crc_byte]
        assert db.encode_message(msg, got) == mine


def test_fast_codec_rejects_values_that_do_not_fit():
    with pytest.raises(ValueError, match=r"SENSOR\.pos_m"):
        MessageCodec("SENSOR").encode({"tick": 1, "pos_m": 6.0})


def test_node_ids():
    assert protocols.frame_id("SENSOR", 1) == 0x21
    assert protocols.frame_id("SENSOR", 15) == 0x2F
    with pytest.raises(ValueError, match="node id 16"):
        protocols.frame_id("SENSOR", 16)


def test_generated_c_is_fresh():
    from protocols import codegen
    assert codegen.main(["--check"]) == 0


def test_param_table_ranges():
    p = protocols.load_params()
    assert p["period_s"].check(1e-4) is None
    assert "out of range" in (p["mass_rfob_kg"].check(-1.0) or "")
    assert "whole number" in (p["watchdog_ticks"].check(2.5) or "")
    assert "must be a number" in (p["lead_enabled"].check(True) or "")


@pytest.mark.parametrize("msg", [m.name for m in protocols.load_db().messages])
def test_decode_many_is_decode_row_by_row(msg):
    """The recorder's vectorized decode gives what decode() gives, frame by frame: on the
    shared vectors and on random frames (zero past the length, as the spool holds them)."""
    c = MessageCodec(msg)
    rng = np.random.default_rng(7)
    datas = [d for m, d, _ in VECTORS if m == msg]
    datas += [bytes(r[:c.length]) for r in rng.integers(0, 256, (300, 8), dtype=np.uint8)]
    rows = np.zeros((len(datas), 8), np.uint8)
    for i, d in enumerate(datas):
        rows[i, :len(d)] = np.frombuffer(d, np.uint8)
    cols = c.decode_many(rows)
    assert set(cols) == {s.name for s in c.signals}
    for i, d in enumerate(datas):
        for name, v in c.decode(d).items():
            assert cols[name][i] == v, (name, d.hex())
