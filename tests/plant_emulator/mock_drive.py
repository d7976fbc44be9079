"""MockDrive: a Python stand-in for the firmware, for unit tests of the tick loop only.

It answers SENSOR with ACTUATION over a socketpair, running the paper's control law in
double precision (Tustin Q filters, previous current into the observers), so that loop
tests run without vcan. The real firmware is the C image; HIL tests use only that.
"""

from __future__ import annotations

import socket
import threading

from plant_emulator.lockstep import CAN_FRAME
from protocols import frame_id
from protocols.codec import MessageCodec


class _Biquad:
    def __init__(self, b: tuple[float, float, float], a: tuple[float, float, float],
                 ts: float) -> None:
        # Tustin of (b0 s^2 + b1 s + b2) / (a0 s^2 + a1 s + a2)
        k = 2.0 / ts
        nb = (b[0] * k * k + b[1] * k + b[2], 2 * b[2] - 2 * b[0] * k * k,
              b[0] * k * k - b[1] * k + b[2])
        na = (a[0] * k * k + a[1] * k + a[2], 2 * a[2] - 2 * a[0] * k * k,
              a[0] * k * k - a[1] * k + a[2])
        self.b = [x / na[0] for x in nb]
        self.a = [x / na[0] for x in na]
        self.s1 = self.s2 = 0.0

    def __call__(self, x: float) -> float:
        y = self.b[0] * x + self.s1
        self.s1 = self.b[1] * x - self.a[1] * y + self.s2
        self.s2 = self.b[2] * x - self.a[2] * y
        return y


class MockDrive(threading.Thread):
    def __init__(self, sock: socket.socket, *, kt_n: float, m_n: float, kt_rfob: float,
                 m_rfob: float, g_dob: float, g_rfob: float, cf: float, ts: float,
                 drop_after_tick: int | None = None) -> None:
        super().__init__(daemon=True)
        self.sock = sock
        self.p = (kt_n, m_n, kt_rfob, m_rfob, cf)
        g, h = g_dob, g_rfob
        self.qd_i = _Biquad((0, 0, g * g), (1, 2 * g, g * g), ts)
        self.qd_x = _Biquad((g * g, 0, 0), (1, 2 * g, g * g), ts)
        self.qr_i = _Biquad((0, 0, h * h), (1, 2 * h, h * h), ts)
        self.qr_x = _Biquad((h * h, 0, 0), (1, 2 * h, h * h), ts)
        self.drop_after_tick = drop_after_tick
        self.sensor = MessageCodec("SENSOR")
        self.act = MessageCodec("ACTUATION")
        self.cmd = MessageCodec("COMMAND")
        self.ids = {m: frame_id(m, 1) for m in ("SENSOR", "ACTUATION", "COMMAND")}

    def run(self) -> None:
        kt_n, m_n, kt_r, m_r, cf = self.p
        u_prev, f_cmd, enabled, x0 = 0.0, 0.0, False, None
        while True:
            try:
                buf = self.sock.recv(16)
            except OSError:
                return
            if not buf:
                return
            cid, dlc, data = CAN_FRAME.unpack(buf)
            if cid == self.ids["COMMAND"]:
                if dlc != 8 or self.cmd.e2e_problem(data[:dlc]) is not None:
                    continue
                c = self.cmd.decode(data[:dlc])
                enabled, f_cmd = c["mode"] == 1, c["force_cmd_n"]
                continue
            if cid != self.ids["SENSOR"]:
                continue
            if dlc != 8 or self.sensor.e2e_problem(data[:dlc]) is not None:
                continue  # the drive's own check: never acted on
            s = self.sensor.decode(data[:dlc])
            if self.drop_after_tick is not None and s["tick"] > self.drop_after_tick:
                return
            u = 0.0
            if enabled:
                x0 = s["pos_m"] if x0 is None else x0
                x = s["pos_m"] - x0
                d_hat = kt_n * self.qd_i(u_prev) - m_n * self.qd_x(x)
                f_hat = kt_r * self.qr_i(u_prev) - m_r * self.qr_x(x)
                a_ref = cf * (f_cmd - f_hat)
                u = min(max((m_n * a_ref + d_hat) / kt_n, -10.0), 10.0)
            u_prev = u
            out = self.act.encode({"tick": s["tick"], "i_ref_a": u, "saturated": 0,
                                   "state": 2 if enabled else 1})
            self.sock.send(CAN_FRAME.pack(self.ids["ACTUATION"], 8, out))
