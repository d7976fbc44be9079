"""The control frames' layout as the tick loops pack and unpack them by hand."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from protocols.codec import MessageCodec
from protocols.e2e import crc_state, word_crc


@dataclass(frozen=True)
class WireLayout:
    """SENSOR and ACTUATION as the tick loops pack and unpack them by hand (shifts and
    masks from the DBC, the CRC from protocols/e2e.toml): one home for both loops."""

    tick_mask: int
    pos_mask: int
    pos_shift: int
    pos_scale: float
    a_tick_mask: int
    i_shift: int
    i_mask: int
    i_len: int
    i_scale: float
    i_sign: int
    state_shift: int
    state_mask: int
    s_crc_byte: int
    a_crc_byte: int
    s_crc: Callable[[int], int]  # the CRC of a SENSOR word sent with sensor_id
    a_crc: Callable[[int], int]

    @classmethod
    def of(cls, sensor_id: int, act_id: int) -> WireLayout:
        sensor, act = MessageCodec("SENSOR"), MessageCodec("ACTUATION")
        s_tick, s_pos = sensor.signal("tick"), sensor.signal("pos_m")
        a_tick, a_i, a_state = act.signal("tick"), act.signal("i_ref_a"), act.signal("state")
        assert sensor.e2e is not None and act.e2e is not None
        return cls(s_tick.mask, s_pos.mask, s_pos.start, s_pos.scale, a_tick.mask,
                   a_i.start, a_i.mask, a_i.length, a_i.scale, 1 << (a_i.length - 1),
                   a_state.start, a_state.mask, sensor.e2e.crc_byte, act.e2e.crc_byte,
                   word_crc(crc_state(sensor_id), sensor.e2e.crc_byte),
                   word_crc(crc_state(act_id), act.e2e.crc_byte))
