"""The Cortex-M4 core on unicorn: memory map, ELF loading, time, exceptions and the core's own
peripherals (SysTick, SCB, NVIC, DWT), after the ARMv7-M Architecture Reference Manual.

Time is counted in core clock cycles (`Timebase.cycles`), one per executed instruction, plus the
idle time skipped at WFI and in busy-waits (`_run.py`); `Timebase.now` is the same in seconds,
following the core clock the RCC model has switched to.

unicorn has no NVIC: exception entry and return are done here. Entry stacks the basic frame
(r0-r3, r12, lr, pc, xPSR, 8-byte aligned as CCR.STKALIGN = 1 asks) on the main stack, sets LR
to EXC_RETURN (0xFFFFFFF9 from thread mode, 0xFFFFFFF1 nested) and jumps to the vector; the
handler's `bx lr` to EXC_RETURN reaches unicorn as CPU exception 8 (EXCP_EXCEPTION_EXIT), where
the registers are restored as they were at entry, the floating-point ones included (saved beside
the frame rather than in an extended frame on the stack: 72 bytes of stack the model does not
use; a handler that edits its stacked frame, as an RTOS's context switch does, is not
supported).
"""

from __future__ import annotations

import ctypes
import struct
from pathlib import Path

import unicorn as U
from unicorn import arm_const as A

FLASH_BASE, FLASH_SIZE = 0x08000000, 1 << 20
SRAM_BASE, SRAM_SIZE = 0x20000000, 128 << 10  # SRAM1 + SRAM2
CCM_BASE, CCM_SIZE = 0x10000000, 64 << 10
SRAM_POWER_ON = 0xA5  # SRAM is undefined at power-up; a pattern, not zeros, shows what relies on it
EXC_SYSTICK = 15
IRQ_BASE = 16
EXCP_EXCEPTION_EXIT = 8  # QEMU's exception number for a branch to EXC_RETURN
FRAME_REGS = (A.UC_ARM_REG_R0, A.UC_ARM_REG_R1, A.UC_ARM_REG_R2, A.UC_ARM_REG_R3,
              A.UC_ARM_REG_R12, A.UC_ARM_REG_LR, A.UC_ARM_REG_PC, A.UC_ARM_REG_XPSR)  # fmt: skip
PRIO_BITS_MASK = 0xF0  # the STM32F4 implements 4 priority bits


class ModelError(RuntimeError):
    """The firmware did something the models do not allow (an unmodelled register, an access
    the chip would fault on, a clock out of range): the run stops, naming it."""


def load_elf(path) -> list[tuple[int, bytes]]:
    """The PT_LOAD segments of a 32-bit little-endian ARM ELF, at their load (physical)
    addresses: what a flasher writes. Raises ValueError if it is not one."""
    data = Path(path).read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1 or data[18:20] != b"\x28\x00":
        raise ValueError("not a 32-bit little-endian ARM ELF image")
    (phoff,) = struct.unpack_from("<I", data, 0x1C)
    phentsize, phnum = struct.unpack_from("<HH", data, 0x2A)
    segments = []
    for i in range(phnum):
        off = phoff + i * phentsize
        if off + 32 > len(data):
            raise ValueError("truncated ELF program header")
        p_type, p_offset, _, p_paddr, p_filesz = struct.unpack_from("<5I", data, off)
        if p_type == 1 and p_filesz:
            if p_offset + p_filesz > len(data):
                raise ValueError("truncated ELF segment")
            segments.append((p_paddr, data[p_offset : p_offset + p_filesz]))
    if not any(FLASH_BASE <= a < FLASH_BASE + FLASH_SIZE for a, _ in segments):
        raise ValueError("no segment in the STM32F405's flash (0x08000000)")
    return segments


class Timebase:
    """Cycles of the core clock since power-on and the same in seconds."""

    def __init__(self, hclk: float):
        self.cycles = 0
        self.now = 0.0
        self.hclk = hclk

    def advance(self, n: int) -> None:
        self.cycles += n
        self.now += n / self.hclk

    def advance_to(self, t: float) -> None:
        if t > self.now:
            n = max(1, int((t - self.now) * self.hclk + 0.999999))
            self.cycles += n
            self.now = max(t, self.now + n / self.hclk - 1e-15)

    def at_cycle(self, c: int) -> float:
        """The time at which cycle count `c` is reached at the present clock."""
        return self.now + (c - self.cycles) / self.hclk


class Peripheral:
    """A memory-mapped block: `read(offset)`, `write(offset, value)`, `next_event()` (the time
    of its next state change, or None) and `update()` (catch up with `tb.now`)."""

    name = "?"
    base = 0
    size = 0x400

    def reset(self) -> None:
        pass

    def read(self, off: int) -> int:
        raise ModelError(f"{self.name}: read of unmodelled register +{off:#x}")

    def write(self, off: int, value: int) -> None:
        raise ModelError(f"{self.name}: write of unmodelled register +{off:#x} = {value:#x}")

    def next_event(self) -> float | None:
        return None

    def update(self) -> None:
        pass

    def irq(self) -> bool:
        """The interrupt line (level) this block drives into the NVIC."""
        return False


def masked_write(old: int, value: int, size: int, off: int) -> tuple[int, int]:
    """A byte/halfword store at offset `off` into the word `old`: (word offset, new word)."""
    if size == 4:
        return off, value
    shift = (off & 3) * 8
    mask = ((1 << (8 * size)) - 1) << shift
    return off & ~3, (old & ~mask) | ((value << shift) & mask)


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

    cvr_frozen = 0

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
        # value v at ticks t means the count was 0 (v + 1 ticks before a reload to rvr) ...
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


class Core:
    """unicorn's Cortex-M4 with flash, SRAM, CCM, the core peripherals and exception handling."""

    def __init__(self, segments, tb: Timebase):
        self.tb = tb
        uc = self.uc = U.Uc(U.UC_ARCH_ARM, U.UC_MODE_THUMB | U.UC_MODE_MCLASS)
        uc.ctl_set_cpu_model(A.UC_CPU_ARM_CORTEX_M4)
        self._flash = ctypes.create_string_buffer(b"\xff" * FLASH_SIZE, FLASH_SIZE)
        rx = U.UC_PROT_READ | U.UC_PROT_EXEC
        uc.mem_map_ptr(FLASH_BASE, FLASH_SIZE, rx, ctypes.addressof(self._flash))
        uc.mem_map_ptr(0, FLASH_SIZE, rx, ctypes.addressof(self._flash))  # boot alias (BOOT0 = 0)
        uc.mem_map(SRAM_BASE, SRAM_SIZE)
        uc.mem_map(CCM_BASE, CCM_SIZE, U.UC_PROT_READ | U.UC_PROT_WRITE)
        uc.mem_write(SRAM_BASE, bytes([SRAM_POWER_ON]) * SRAM_SIZE)
        for addr, data in segments:
            if not FLASH_BASE <= addr and addr + len(data) <= FLASH_BASE + FLASH_SIZE:
                raise ValueError(f"segment at {addr:#x} is outside the flash")
            ctypes.memmove(ctypes.addressof(self._flash) + addr - FLASH_BASE, data, len(data))
        self.nvic = Nvic(self)
        self.systick = SysTick(tb, self.nvic)
        self.scs = CorePeripherals(self)
        self.dwt = Dwt(self)
        self.frames: list[tuple] = []
        self.reset_request: str | None = None
        self.exception_exit = False
        uc.hook_add(U.UC_HOOK_INTR, self._on_intr)

    def flash_bytes(self, n: int) -> bytes:
        return self._flash.raw[:n]

    def _on_intr(self, uc, intno, _data):
        if intno == EXCP_EXCEPTION_EXIT:
            self.exception_exit = True
        else:
            self.reset_request = f"CPU exception {intno} at {self.pc():#010x}"
        uc.emu_stop()

    def pc(self) -> int:
        return self.uc.reg_read(A.UC_ARM_REG_PC)

    def primask(self) -> bool:
        return bool(self.uc.reg_read(A.UC_ARM_REG_PRIMASK) & 1)

    def reset(self) -> None:
        """The core's state after a system reset (SRAM keeps its contents)."""
        uc = self.uc
        for r in range(A.UC_ARM_REG_R0, A.UC_ARM_REG_R12 + 1):
            uc.reg_write(r, 0)
        sp, pc = struct.unpack("<II", self._flash.raw[:8])
        uc.reg_write(A.UC_ARM_REG_PRIMASK, 0)
        uc.reg_write(A.UC_ARM_REG_CONTROL, 0)
        uc.reg_write(A.UC_ARM_REG_MSP, sp)
        uc.reg_write(A.UC_ARM_REG_SP, sp)
        uc.reg_write(A.UC_ARM_REG_LR, 0xFFFFFFFF)
        uc.reg_write(A.UC_ARM_REG_PC, pc & ~1)
        for dev in (self.nvic, self.systick, self.scs, self.dwt):
            dev.reset()
        self.frames.clear()
        self.reset_request = None

    def enter(self, n: int, nested: bool) -> None:
        uc = self.uc
        vals = list(uc.reg_read_batch(FRAME_REGS))
        sp = uc.reg_read(A.UC_ARM_REG_SP) - 32
        if sp & 4:
            sp -= 4
            vals[7] |= 1 << 9
        vals[7] |= 1 << 24  # the stacked xPSR has T set
        if not SRAM_BASE <= sp < SRAM_BASE + SRAM_SIZE:
            raise ModelError(f"stack overflow: exception frame at {sp:#x}")
        uc.mem_write(sp, struct.pack("<8I", *vals))
        self.frames.append(uc.context_save())
        (vector,) = struct.unpack("<I", uc.mem_read(self.scs.vtor + 4 * n, 4))
        uc.reg_write_batch([(A.UC_ARM_REG_SP, sp), (A.UC_ARM_REG_LR, 0xFFFFFFF1 if nested else
                            0xFFFFFFF9), (A.UC_ARM_REG_PC, vector & ~1)])  # fmt: skip

    def leave(self) -> None:
        """Exception return: the registers as they were at entry (the frame is on the stack as
        the architecture puts it, but is not read back: a handler that edits it is not
        supported)."""
        self.uc.context_restore(self.frames.pop())
