"""The System Control Space of the Cortex-M4 (ARMv7-M Architecture Reference Manual, B3):
SysTick, the NVIC (pending, active, enabled, priorities, PRIMASK), the SCB registers the firmware
uses, and the DWT cycle counter."""

from __future__ import annotations

from typing import Any, Protocol

from ._bus import ModelError, Peripheral, Timebase, masked_write


class Core(Protocol):
    """What the system control space needs of the core (`_cpu.Core`, which owns these models)."""

    nvic: Any
    systick: Any
    scs: Any
    reset_request: str | None

    def primask(self) -> bool: ...
    def enter(self, n: int, nested: bool) -> None: ...
    def leave(self) -> None: ...


EXC_SYSTICK = 15
IRQ_BASE = 16
PRIO_BITS_MASK = 0xF0  # the STM32F4 implements 4 priority bits


class SysTick:
    """SysTick (ARMv7-M B3.3): a 24-bit down-counter of the core clock (CLKSOURCE 1) or of
    HCLK / 8 (the STM32's external reference); reaching 0 sets COUNTFLAG and pends exception 15
    when TICKINT is set."""

    def __init__(self, tb: Timebase, nvic: Nvic):
        self.tb, self.nvic = tb, nvic
        self.reset()

    def reset(self) -> None:
        self.csr = 0
        self.rvr = 0
        self.base = 0  # the cycle (in counter ticks) at which the count was last 0
        self.countflag = False
        self.fired = 0  # wraps already accounted for since base
        self.cvr_frozen = 0  # the count while the counter is off

    def _div(self) -> int:
        return 1 if self.csr & 4 else 8

    def _ticks(self) -> int:
        return self.tb.cycles // self._div()

    def _wraps(self) -> int:
        e = self._ticks() - self.base
        return e // (self.rvr + 1) if self.rvr else 0

    def value(self) -> int:
        if not self.csr & 1 or not self.rvr:
            return self.cvr_frozen
        e = self._ticks() - self.base
        return 0 if e % (self.rvr + 1) == 0 and e else (self.rvr - (e - 1) % (self.rvr + 1))

    def update(self) -> None:
        if not self.csr & 1 or not self.rvr:
            return
        w = self._wraps()
        if w > self.fired:
            self.fired = w
            self.countflag = True
            if self.csr & 2:
                self.nvic.pend(EXC_SYSTICK)

    def next_event(self) -> float | None:
        if not self.csr & 1 or not self.rvr:
            return None
        tick = self.base + (self.fired + 1) * (self.rvr + 1)
        return self.tb.at_cycle(tick * self._div())

    def read(self, off: int) -> int:
        if off == 0x0:
            v = self.csr | (self.countflag << 16)
            self.countflag = False
            return v
        if off == 0x4:
            return self.rvr
        if off == 0x8:
            return self.value()
        if off == 0xC:
            return 0  # CALIB: no reference value given
        raise ModelError(f"SysTick: read +{off:#x}")

    def write(self, off: int, value: int) -> None:
        if off == 0x0:
            was_on = self.csr & 1
            self.cvr_frozen = self.value()
            self.csr = value & 7
            if self.csr & 1 and not was_on:
                # counting resumes from the frozen value: base so that value() == frozen
                self._restart(self.cvr_frozen)
        elif off == 0x4:
            self.rvr = value & 0xFFFFFF
        elif off == 0x8:  # any write clears the count and COUNTFLAG
            self.cvr_frozen = 0
            self.countflag = False
            self._restart(0)
        else:
            raise ModelError(f"SysTick: write +{off:#x}")

    def _restart(self, value: int) -> None:
        # the count reads `value` now: it was last 0 (then reloaded) rvr - value + 1 ticks ago
        t = self._ticks()
        if value == 0:
            self.base = t
        else:
            self.base = t - (self.rvr - value + 1)
        self.fired = self._wraps() if self.rvr else 0


class Nvic:
    """Pending, active and enabled exceptions, priorities, and the PRIMASK check; `take()`
    enters the most urgent exception that may preempt."""

    def __init__(self, core: Core):
        self.core = core
        self.lines: dict[int, Peripheral] = {}  # exception number -> the model driving it
        self.reset()

    def reset(self) -> None:
        self.pending: set[int] = set()
        self.active: list[int] = []  # nesting order
        self.iser = [0] * 3
        self.ipr = bytearray(96)
        self.shpr3 = 0

    def pend(self, n: int) -> None:
        self.pending.add(n)

    def priority(self, n: int) -> int:
        if n == EXC_SYSTICK:
            return (self.shpr3 >> 24) & PRIO_BITS_MASK
        return self.ipr[n - IRQ_BASE] & PRIO_BITS_MASK

    def enabled(self, n: int) -> bool:
        if n < IRQ_BASE:
            return True
        i = n - IRQ_BASE
        return bool(self.iser[i // 32] >> (i % 32) & 1)

    def sample_lines(self) -> None:
        for n, dev in self.lines.items():
            if dev.irq() and n not in self.active:
                self.pending.add(n)

    def any_pending(self) -> bool:
        """A pending, enabled exception (what wakes WFI, PRIMASK or not)."""
        self.sample_lines()
        return any(self.enabled(n) for n in self.pending)

    def take(self) -> bool:
        self.sample_lines()
        if self.core.primask():
            return False
        current = min((self.priority(a) for a in self.active), default=256)
        ready = [n for n in self.pending if self.enabled(n) and self.priority(n) < current]
        if not ready:
            return False
        n = min(ready, key=lambda e: (self.priority(e), e))
        self.pending.discard(n)
        self.active.append(n)
        self.core.enter(n, nested=len(self.active) > 1)
        return True

    def exit(self) -> None:
        if not self.active:
            raise ModelError("exception return outside a handler")
        self.active.pop()
        self.core.leave()


class CorePeripherals(Peripheral):
    """The System Control Space page (0xE000E000): SysTick, NVIC, SCB, DEMCR."""

    name = "SCS"
    base = 0xE000E000
    size = 0x1000

    def __init__(self, core: Core):
        self.core = core
        self.reset()

    def reset(self) -> None:
        self.vtor = 0
        self.cpacr = 0
        self.demcr = 0

    def read(self, off: int) -> int:
        nvic, st = self.core.nvic, self.core.systick
        if 0x10 <= off < 0x20:
            return st.read(off - 0x10)
        if 0x100 <= off < 0x10C:
            return nvic.iser[(off - 0x100) // 4]
        if 0x400 <= off < 0x460:
            return int.from_bytes(nvic.ipr[off - 0x400 : off - 0x400 + 4], "little")
        regs = {0xD00: 0x410FC241, 0xD08: self.vtor, 0xD20: nvic.shpr3, 0xD88: self.cpacr,
                0xDFC: self.demcr, 0xD14: 0x200, 0xD0C: 0xFA050000}  # fmt: skip
        if off == 0xD04:
            return (EXC_SYSTICK in nvic.pending) << 26 | (nvic.active[-1] if nvic.active else 0)
        if off in regs:
            return regs[off]
        return super().read(off)

    def write(self, off: int, value: int) -> None:
        nvic = self.core.nvic
        if 0x10 <= off < 0x20:
            self.core.systick.write(off - 0x10, value)
        elif 0x100 <= off < 0x10C:
            nvic.iser[(off - 0x100) // 4] |= value
        elif 0x180 <= off < 0x18C:
            nvic.iser[(off - 0x180) // 4] &= ~value
        elif 0x400 <= off < 0x460:
            nvic.ipr[off - 0x400 : off - 0x400 + 4] = value.to_bytes(4, "little")
        elif off == 0xD04:  # ICSR: PENDSTSET 26, PENDSTCLR 25
            if value >> 26 & 1:
                nvic.pend(EXC_SYSTICK)
            if value >> 25 & 1:
                nvic.pending.discard(EXC_SYSTICK)
        elif off == 0xD08:
            self.vtor = value & 0xFFFFFF80
        elif off == 0xD0C:  # AIRCR: VECTKEY 0x05FA, SYSRESETREQ
            if value >> 16 == 0x05FA and value & 4:
                self.core.reset_request = "SYSRESETREQ"
        elif off == 0xD20:
            nvic.shpr3 = value
        elif off == 0xD88:
            self.cpacr = value
        elif off == 0xDFC:
            self.demcr = value
        else:
            super().write(off, value)

    def byte_write(self, off: int, value: int, size: int) -> None:
        if 0x400 <= off < 0x460:
            nvic = self.core.nvic
            nvic.ipr[off - 0x400 : off - 0x400 + size] = value.to_bytes(size, "little")
        elif 0xD18 <= off < 0xD24 and off >= 0xD20:
            _, word = masked_write(self.core.nvic.shpr3, value, size, off)
            self.core.nvic.shpr3 = word
        else:
            raise ModelError(f"SCS: {size}-byte write at +{off:#x}")


class Dwt(Peripheral):
    """DWT's cycle counter: CYCCNT counts core cycles while DEMCR.TRCENA and CYCCNTENA are set."""

    name = "DWT"
    base = 0xE0001000
    size = 0x1000

    def __init__(self, core: Core):
        self.core = core
        self.reset()

    def reset(self) -> None:
        self.ctrl = 0x40000000  # NUMCOMP = 4
        self.held = 0
        self.origin = None  # cycle count at which CYCCNT was 0, while counting

    def _counting(self) -> bool:
        return bool(self.ctrl & 1 and self.core.scs.demcr >> 24 & 1)

    def cyccnt(self) -> int:
        if self.origin is None:
            return self.held
        return (self.core.tb.cycles - self.origin) & 0xFFFFFFFF

    def read(self, off: int) -> int:
        if off == 0x0:
            return self.ctrl
        if off == 0x4:
            return self.cyccnt() if self._counting() else self.held
        return super().read(off)

    def write(self, off: int, value: int) -> None:
        now = self.cyccnt()
        if off == 0x0:
            self.ctrl = (self.ctrl & ~1) | (value & 1)
        elif off == 0x4:
            now = value
        else:
            super().write(off, value)
        self.held = now
        self.origin = self.core.tb.cycles - now if self._counting() else None
