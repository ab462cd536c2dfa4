"""I2C1 as a master (RM0090 section 27, the F4's I2C v1) on a bus with one slave, and the bus
lines as the pins see them.

Timing: the SCL period follows CCR and PCLK1 (standard mode 2 CCR, fast mode 3 CCR or 25 CCR
with DUTY, in PCLK1 cycles); a START or STOP takes one SCL period, a byte nine (eight data bits
and the acknowledge). The sequence and its flags:

- START (CR1.START): generated once the bus is free (BUSY clear), or as a repeated start after
  the byte in progress; SB, MSL and BUSY set, START cleared. SB is cleared by reading SR1 and
  then writing DR (the address byte).
- the address byte: ADDR when the slave acknowledges (TRA from the R/W bit), AF when it does
  not. ADDR is cleared by reading SR1, then SR2; the transfer starts after that.
- transmitter: DR feeds the shift register (TXE while DR is empty); BTF when the shift register
  is done and DR is empty: SCL is then stretched until DR is written, STOP or START.
- receiver: each byte is acknowledged as CR1.ACK says when it ends; it goes to DR (RXNE) or,
  with DR still full, waits in the shift register (BTF) with SCL stretched until DR is read.
- STOP (CR1.STOP): after the byte in progress; BUSY and MSL clear one SCL period later.

A slave acknowledged on a read keeps sending: a STOP then finds SDA held low by the slave's next
bit, and the bus stays busy until SCL is clocked by hand (`Bus`). As the STM32F4 errata
describe, once SDA or SCL has been seen low with PE set, BUSY stays set until SWRST.
A setup the bus cannot work with (FREQ not PCLK1, SCL above the slave's 400 kHz) is a
`ModelError`; a DR write the chip ignores or loses is recorded in `misuses`.
"""

from __future__ import annotations

from ._bus import ModelError, Peripheral, Timebase

SB, ADDR, BTF, STOPF, RXNE, TXE, BERR, ARLO, AF = 1, 2, 4, 16, 64, 128, 256, 512, 1024
MSL, BUSY, TRA = 1, 2, 4
MAX_SCL_HZ = 400e3


class Bus:
    """The SDA and SCL lines: what the pins drive (I2C1's pads, or GPIO during a recovery) and
    a slave that holds SDA low for `stuck_bits` SCL pulses (a transfer cut by a reset)."""

    def __init__(self, stuck_bits: int = 0):
        self.stuck_bits = stuck_bits
        self.scl_gpio = 1  # SCL as the GPIO drives it (1: released)
        self.sda_gpio = 1

    def sda(self) -> int:
        return 0 if self.stuck_bits else self.sda_gpio

    def scl(self) -> int:
        return self.scl_gpio

    def gpio_lines(self, scl: int, sda: int) -> None:
        """The pins as GPIO open-drain outputs changed: a rising SCL clocks the stuck slave."""
        if scl and not self.scl_gpio and self.stuck_bits:
            self.stuck_bits -= 1
        self.scl_gpio, self.sda_gpio = scl, sda


class I2c1(Peripheral):
    name = "I2C1"
    base = 0x40005400

    def __init__(self, tb: Timebase, pclk1, bus: Bus, slave, pins_ok):
        self.tb, self.pclk1, self.bus, self.slave, self.pins_ok = tb, pclk1, bus, slave, pins_ok
        self.misuses: list[str] = []
        self.transfers = 0  # transfers that ended in a clean STOP
        self.stuck = 0  # STOPs the slave's SDA blocked (the last byte of a read acknowledged)
        self.reset()

    def reset(self) -> None:
        self.cr1 = self.cr2 = self.oar1 = self.oar2 = self.ccr = 0
        self.trise = 2
        self._clear_state()

    def _clear_state(self) -> None:
        self.sr1 = self.sr2 = 0
        self.dr = 0
        self.dr_full = False
        self.shift = None  # byte being sent (tx) or waiting (rx, BTF)
        self.event = None  # (time, callable)
        self.sr1_read = False
        self.pending_stop = self.pending_start = False
        self.latched = False
        self.receiving = False
        self.last_acked = False
        self.slave_sending = False

    # -- timing -------------------------------------------------------------------------------

    def bit_time(self) -> float:
        pclk, ccr = self.pclk1(), self.ccr & 0xFFF
        if self.ccr >> 15 & 1:
            cycles = ccr * (25 if self.ccr >> 14 & 1 else 3)
        else:
            cycles = 2 * ccr
        if cycles == 0:
            raise ModelError("I2C1: CCR is 0")
        return cycles / pclk

    def _check_setup(self) -> None:
        mhz = self.cr2 & 0x3F
        pclk_mhz = int(self.pclk1() / 1e6)
        if mhz != pclk_mhz:
            raise ModelError(f"I2C1: CR2.FREQ {mhz} MHz but PCLK1 is {self.pclk1() / 1e6:g} MHz")
        if 1 / self.bit_time() > MAX_SCL_HZ * 1.01:
            raise ModelError(f"I2C1: SCL at {1e-3 / self.bit_time():.0f} kHz (the MPU6050: 400)")

    def _after(self, bits: float, fn) -> None:
        self.event = (self.tb.now + bits * self.bit_time(), fn)

    def next_event(self) -> float | None:
        return self.event[0] if self.event else None

    def update(self) -> None:
        while self.event and self.event[0] <= self.tb.now:
            fn = self.event[1]
            self.event = None
            fn()

    def line_low(self) -> bool:
        return not self.bus.sda() or not self.bus.scl()

    def busy(self) -> bool:
        if self.cr1 & 1 and self.line_low() and not self.sr2 & MSL:
            self.latched = True  # the analog filter's stuck BUSY (errata)
        return bool(self.sr2 & BUSY) or self.latched or (self.cr1 & 1 and self.line_low())

    # -- the sequence -------------------------------------------------------------------------

    def _start(self) -> None:
        self.pending_start = False
        if not self.pins_ok() or (self.busy() and not self.sr2 & MSL):
            self.pending_start = True  # waits for a free bus
            return
        self._after(1, self._start_done)

    def _start_done(self) -> None:
        self.cr1 &= ~(1 << 8)
        self.sr1 = (self.sr1 & ~(ADDR | BTF | RXNE)) | SB
        self.sr1_read = False  # SR1 must be read again, with SB set
        self.sr2 |= MSL | BUSY
        self.receiving = self.slave_sending = False
        self.shift, self.dr_full = None, False

    def _address(self, byte: int) -> None:
        self._after(9, lambda: self._address_done(byte))

    def _address_done(self, byte: int) -> None:
        self.sr1_read = False
        if self.slave.address(byte):
            self.sr1 |= ADDR
            self.sr2 = (self.sr2 | TRA) if not byte & 1 else (self.sr2 & ~TRA)
        else:
            self.sr1 |= AF
        self._pending()

    def _stop(self) -> None:
        self.pending_stop = False
        if self.slave_sending and self.last_acked:
            # the slave drives its next bit; the master cannot raise SDA for the STOP
            self.bus.stuck_bits = 9
            self.stuck += 1
            self.slave_sending = False
            self.cr1 &= ~(1 << 9)
            return
        self._after(1, self._stop_done)

    def _stop_done(self) -> None:
        self.transfers += 1
        self.cr1 &= ~(1 << 9)
        self.sr2 &= ~(MSL | BUSY | TRA)
        self.sr1 &= ~BTF
        self.receiving = self.slave_sending = False
        self.slave.stop()
        if self.pending_start:
            self._start()

    def _pending(self) -> bool:
        """A STOP or repeated START waiting for the end of a byte: do it now."""
        if self.pending_stop:
            self._stop()
            return True
        if self.pending_start:
            self._start()
            return True
        return False

    def _tx_next(self) -> None:
        if self.dr_full:
            self.shift, self.dr_full = self.dr, False
            self.sr1 |= TXE
            self._after(9, self._tx_done)
        else:
            self.shift = None
            self.sr1 |= BTF | TXE
            self.sr1_read = False
            self._pending()

    def _tx_done(self) -> None:
        if self.pending_stop and self.dr_full:
            # STOP asked for before the last byte left DR: the STOP follows this byte, and the
            # byte in DR is never sent
            self.misuse("STOP set while DR still held a byte (before BTF): the byte is not sent")
            self.dr_full = False
        if not self.slave.write(self.shift):
            self.sr1 |= AF
            self.shift = None
            self._pending()
            return
        self._tx_next()

    def _rx_begin(self) -> None:
        self.receiving = self.slave_sending = True
        self._after(9, self._rx_done)

    def _rx_done(self) -> None:
        byte = self.slave.read()
        self.last_acked = bool(self.cr1 >> 10 & 1)
        self.slave_sending = self.last_acked
        if self.sr1 & RXNE:
            self.shift = byte
            self.sr1 |= BTF
            self.sr1_read = False
            return
        self.dr, self.sr1 = byte, self.sr1 | RXNE
        self._rx_continue()

    def _rx_continue(self) -> None:
        if self._pending():
            return
        if self.last_acked:
            self._rx_begin()

    # -- registers ----------------------------------------------------------------------------

    def read(self, off: int) -> int:
        if off == 0x00:
            return self.cr1
        if off == 0x04:
            return self.cr2
        if off == 0x10:  # DR
            value = self.dr
            if self.sr1 & RXNE:
                self.sr1 &= ~RXNE
                if self.shift is not None and self.sr1 & BTF:
                    self.dr, self.shift = self.shift, None
                    self.sr1 = (self.sr1 & ~BTF) | RXNE
                    self._rx_continue()
            return value
        if off == 0x14:
            self.sr1_read = True
            return self.sr1
        if off == 0x18:
            value = self.sr2 | (BUSY if self.busy() else 0)
            if self.sr1 & ADDR and self.sr1_read:
                self.sr1 &= ~ADDR
                self.sr1_read = False
                if self.sr2 & TRA:
                    self.sr1 |= TXE
                    if self.dr_full:
                        self._tx_next()
                else:
                    self._rx_begin()
            return value
        if off == 0x1C:
            return self.ccr
        if off == 0x20:
            return self.trise
        if off in (0x08, 0x0C):
            return self.oar1 if off == 0x08 else self.oar2
        return super().read(off)

    def write(self, off: int, value: int) -> None:
        if off == 0x00:
            self._write_cr1(value & 0xFFFF)
        elif off == 0x04:
            self.cr2 = value & 0x1F3F
        elif off == 0x08:
            self.oar1 = value
        elif off == 0x0C:
            self.oar2 = value
        elif off == 0x10:
            self._write_dr(value & 0xFF)
        elif off == 0x14:  # error flags are cleared by writing 0 (rc_w0)
            self.sr1 &= value | ~(BERR | ARLO | AF | (1 << 11) | (1 << 14))
        elif off == 0x1C:
            if self.cr1 & 1:
                raise ModelError("I2C1: CCR written while PE is set")
            self.ccr = value & 0xDFFF
        elif off == 0x20:
            if self.cr1 & 1:
                raise ModelError("I2C1: TRISE written while PE is set")
            self.trise = value & 0x3F
        else:
            super().write(off, value)

    def _write_cr1(self, value: int) -> None:
        old = self.cr1
        if value >> 15 & 1:  # SWRST: everything back to its reset state
            self.reset()
            self.cr1 = 1 << 15
            return
        if not value & 1:
            self.cr1 = value & ~((1 << 8) | (1 << 9))
            if old & 1:
                self._clear_state()
            return
        if not old & 1:
            self._check_setup()
        self.cr1 = value
        if value >> 8 & 1 and not old >> 8 & 1:
            if self.event or (self.receiving and not self.sr1 & BTF):
                self.pending_start = True
            else:
                self._start()
        if value >> 9 & 1 and not old >> 9 & 1:
            if self.sr2 & MSL and (self.event or (self.receiving and not self.sr1 & (RXNE | BTF))):
                self.pending_stop = True
            elif self.sr2 & MSL:
                self._stop()

    def _write_dr(self, byte: int) -> None:
        if self.sr1 & SB and self.sr1_read:
            self.sr1 &= ~SB
            self.sr1_read = False
            self.dr = byte
            self._address(byte)
            return
        if self.sr1 & BTF and self.sr1_read:
            self.sr1 &= ~BTF
        if self.sr2 & TRA and self.sr2 & MSL:
            if self.dr_full:
                self.misuse("DR written while TXE is clear: the byte in DR is lost")
            self.dr, self.dr_full = byte, True
            self.sr1 &= ~TXE
            if not self.sr1 & ADDR and self.shift is None and not self.event:
                self._tx_next()
            return
        self.misuse(f"DR written outside a transfer (SR1 {self.sr1:#x}): ignored")

    def misuse(self, what: str) -> None:
        """What the chip survives but does not do as asked: counted, named once."""
        self.misuses.append(what)
