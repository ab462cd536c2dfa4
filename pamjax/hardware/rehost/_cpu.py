"""The Cortex-M4 core on unicorn: memory map, ELF loading and exception entry and return (the
core's own peripherals are in `_scs`), after the ARMv7-M Architecture Reference Manual.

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

from ._bus import ModelError, Timebase
from ._scs import CorePeripherals, Dwt, Nvic, SysTick

FLASH_BASE, FLASH_SIZE = 0x08000000, 1 << 20
SRAM_BASE, SRAM_SIZE = 0x20000000, 128 << 10  # SRAM1 + SRAM2
CCM_BASE, CCM_SIZE = 0x10000000, 64 << 10
SRAM_POWER_ON = 0xA5  # SRAM is undefined at power-up; a pattern, not zeros, shows what relies on it
EXCP_EXCEPTION_EXIT = 8  # QEMU's exception number for a branch to EXC_RETURN
FRAME_REGS = (A.UC_ARM_REG_R0, A.UC_ARM_REG_R1, A.UC_ARM_REG_R2, A.UC_ARM_REG_R3,
              A.UC_ARM_REG_R12, A.UC_ARM_REG_LR, A.UC_ARM_REG_PC, A.UC_ARM_REG_XPSR)  # fmt: skip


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
