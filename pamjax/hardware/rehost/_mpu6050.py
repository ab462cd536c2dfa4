"""The MPU6050 as an I2C slave (register map revision 4.2): address 0x68 (AD0 low), a register
pointer set by the first byte written and incremented on every byte read or written, reset
values (PWR_MGMT_1 = 0x40: asleep; WHO_AM_I = 0x68), DEVICE_RESET, and data registers that show
the joint: gyro z = the joint's rate, accelerometer x, y = gravity turned by the joint's angle
(x = g sin(angle), y = g cos(angle), the pulley's axis along z and horizontal), each in the
full-scale range GYRO_CONFIG and ACCEL_CONFIG select, rounded to an LSB and clipped to int16.

The values come from `sample()` (the board's plant with the emulator's sensor noise and
quantisation), drawn once per burst read at its first data byte: a burst is one sample, as
the chip's read shadow registers make it. Asleep, or within the gyro's 30 ms start-up after
waking, the data registers hold their last values (zeros from power-on). The DLPF's delay and
the sample-rate divider are not modelled: the plant's state is held over each period.
"""

from __future__ import annotations

import math

ADDRESS = 0x68
PWR_MGMT_1, WHO_AM_I, GYRO_CONFIG, ACCEL_CONFIG = 0x6B, 0x75, 0x1B, 0x1C
ACCEL_XOUT_H, TEMP_OUT_H, GYRO_ZOUT_H = 0x3B, 0x41, 0x47
GYRO_LSB_PER_DPS = (131.0, 65.5, 32.8, 16.4)
ACCEL_LSB_PER_G = (16384.0, 8192.0, 4096.0, 2048.0)
START_UP_S = 30e-3
TEMP_25C = round((25.0 - 36.53) * 340.0)


def _int16(x: float) -> int:
    return max(-32768, min(32767, round(x))) & 0xFFFF


class Mpu6050:
    def __init__(self, now, sample, present: bool = True):
        self.now, self.sample, self.present = now, sample, present
        self.power_on()

    def power_on(self) -> None:
        self.regs = bytearray(128)
        self.regs[PWR_MGMT_1] = 0x40
        self.regs[WHO_AM_I] = ADDRESS
        self.ptr = 0
        self.first = False  # the next written byte is the register pointer
        self.reading = False
        self.awake_at = None

    def address(self, byte: int) -> bool:
        if not self.present or byte >> 1 != ADDRESS:
            return False
        self.first = not byte & 1
        self.reading = bool(byte & 1)
        self.fresh = True
        return True

    def write(self, byte: int) -> bool:
        if self.first:
            self.ptr, self.first = byte & 0x7F, False
            return True
        if self.ptr == PWR_MGMT_1:
            if byte & 0x80:
                self.power_on()
                return True
            if not byte & 0x40 and self.regs[PWR_MGMT_1] & 0x40:
                self.awake_at = self.now() + START_UP_S
        if self.ptr != WHO_AM_I:
            self.regs[self.ptr] = byte
        self.ptr = (self.ptr + 1) & 0x7F
        return True

    def read(self) -> int:
        if self.fresh and ACCEL_XOUT_H <= self.ptr <= GYRO_ZOUT_H + 1:
            self._latch()
        self.fresh = False
        value = self.regs[self.ptr]
        self.ptr = (self.ptr + 1) & 0x7F
        return value

    def stop(self) -> None:
        self.reading = False

    def _latch(self) -> None:
        awake = not self.regs[PWR_MGMT_1] & 0x40
        if not awake or self.awake_at is None or self.now() < self.awake_at:
            return
        angle, rate = self.sample()
        g = ACCEL_LSB_PER_G[(self.regs[ACCEL_CONFIG] >> 3) & 3]
        dps = GYRO_LSB_PER_DPS[(self.regs[GYRO_CONFIG] >> 3) & 3]
        values = (g * math.sin(angle), g * math.cos(angle), 0.0, TEMP_25C, 0.0, 0.0,
                  math.degrees(rate) * dps)  # fmt: skip
        for i, v in enumerate(values):
            word = _int16(v)
            self.regs[ACCEL_XOUT_H + 2 * i] = word >> 8
            self.regs[ACCEL_XOUT_H + 2 * i + 1] = word & 0xFF
