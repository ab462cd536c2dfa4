"""RCC, FLASH interface and PWR of the STM32F405 (RM0090 sections 6, 3 and 5).

The clock tree as far as the firmware uses it: HSI (16 MHz, on and ready from reset), HSE (ready
`HSE_STARTUP_S` after HSEON, or never when the crystal is dead), the main PLL (ready
`PLL_LOCK_S` after PLLON from a ready source, its M/N/P checked against the manual's ranges),
the system clock switch (SWS follows SW once the source is ready), the AHB/APB prescalers with
the APB limits (42 / 84 MHz), and the flash wait states RM0090's table 10 asks at 2.7-3.6 V.
A clock out of range or too few wait states for it is a `ModelError`: the chip would misread its
flash. Peripheral clock enables (AHB1ENR, APB1ENR, APB2ENR) gate the other models' registers
(`_run.py`); APB1RSTR resets I2C1.
"""

from __future__ import annotations

from ._bus import ModelError, Peripheral, Timebase

HSI_HZ = 16e6
HSE_STARTUP_S = 2e-3  # datasheet t_SU(HSE), typical
PLL_LOCK_S = 100e-6  # datasheet t_LOCK, typical
SWITCH_S = 1e-6
MAX_HCLK, MAX_PCLK1, MAX_PCLK2 = 168e6, 42e6, 84e6
WS_LIMIT_HZ = (30e6, 60e6, 90e6, 120e6, 150e6, 168e6)  # HCLK max for 0..5 wait states
AHB_DIV = {8: 2, 9: 4, 10: 8, 11: 16, 12: 64, 13: 128, 14: 256, 15: 512}
APB_DIV = {4: 2, 5: 4, 6: 8, 7: 16}


class Rcc(Peripheral):
    name = "RCC"
    base = 0x40023800

    def __init__(self, tb: Timebase, hse_hz: float, hse_dead: bool, on_reset_i2c):
        self.tb, self.hse_hz, self.hse_dead = tb, hse_hz, hse_dead
        self.on_reset_i2c = on_reset_i2c
        self.flash_latency = 0
        self.reset()

    def reset(self) -> None:
        self.cr = 0x83  # HSION, HSIRDY, HSITRIM 16
        self.pllcfgr = 0x24003010
        self.cfgr = 0
        self.enr = {0x30: 0x00100000, 0x40: 0, 0x44: 0}  # AHB1ENR (CCMDATARAMEN), APB1ENR, APB2ENR
        self.apb1rstr = 0
        self.hse_ready_at = None
        self.pll_ready_at = None
        self.sws_at = None
        self.tb.hclk = HSI_HZ
        self.sws = 0

    # -- derived clocks ---------------------------------------------------------------------

    def _source_hz(self, sw: int) -> float | None:
        if sw == 0:
            return HSI_HZ
        if sw == 1:
            return self.hse_hz if self.cr >> 17 & 1 else None
        if sw == 2:
            return self.pll_hz() if self.cr >> 25 & 1 else None
        return None

    def pll_hz(self) -> float:
        m, n, p = (
            self.pllcfgr & 0x3F,
            (self.pllcfgr >> 6) & 0x1FF,
            2 * (((self.pllcfgr >> 16) & 3) + 1),
        )
        src = self.hse_hz if self.pllcfgr >> 22 & 1 else HSI_HZ
        return src / m * n / p

    def _pll_ok(self) -> str | None:
        m, n = self.pllcfgr & 0x3F, (self.pllcfgr >> 6) & 0x1FF
        src = self.hse_hz if self.pllcfgr >> 22 & 1 else HSI_HZ
        if not 2 <= m <= 63 or not 50 <= n <= 432:
            return f"PLLM {m} / PLLN {n} out of range"
        vco_in, vco = src / m, src / m * n
        if not 0.95e6 <= vco_in <= 2.1e6 or not 100e6 <= vco <= 432e6:
            return f"VCO input {vco_in / 1e6:g} MHz / output {vco / 1e6:g} MHz out of range"
        if self.pll_hz() > MAX_HCLK * 1.0001:
            return f"PLL output {self.pll_hz() / 1e6:g} MHz above 168 MHz"
        return None

    def hclk(self) -> float:
        return self.tb.hclk

    def pclk(self, bus: int) -> float:
        field = (self.cfgr >> (10 if bus == 1 else 13)) & 7
        return self.hclk() / APB_DIV.get(field, 1)

    def timer_clk(self, bus: int) -> float:
        field = (self.cfgr >> (10 if bus == 1 else 13)) & 7
        return self.pclk(bus) * (2 if field in APB_DIV else 1)

    def enabled(self, reg: int, bit: int) -> bool:
        return bool(self.enr[reg] >> bit & 1)

    # -- events -------------------------------------------------------------------------------

    def next_event(self) -> float | None:
        times = [t for t in (self.hse_ready_at, self.pll_ready_at, self.sws_at) if t is not None]
        return min(times) if times else None

    def update(self) -> None:
        now = self.tb.now
        if self.hse_ready_at is not None and now >= self.hse_ready_at:
            self.cr |= 1 << 17
            self.hse_ready_at = None
        if self.pll_ready_at is not None and now >= self.pll_ready_at:
            self.cr |= 1 << 25
            self.pll_ready_at = None
        if self.sws_at is not None and now >= self.sws_at:
            self._switch()

    def _switch(self) -> None:
        sw = self.cfgr & 3
        hz = self._source_hz(sw)
        self.sws_at = None
        if hz is None:
            return  # stays on the old source until the new one is ready
        hpre = AHB_DIV.get((self.cfgr >> 4) & 15, 1)
        hclk = hz / hpre
        self.check_flash(hclk)
        self.tb.hclk = hclk
        self.sws = sw
        for bus, limit in ((1, MAX_PCLK1), (2, MAX_PCLK2)):
            if self.pclk(bus) > limit * 1.0001:
                raise ModelError(f"APB{bus} at {self.pclk(bus) / 1e6:g} MHz (max {limit / 1e6:g})")

    def check_flash(self, hclk: float) -> None:
        if hclk > WS_LIMIT_HZ[min(self.flash_latency, 5)] * 1.0001:
            raise ModelError(
                f"HCLK {hclk / 1e6:g} MHz with {self.flash_latency} flash wait states "
                f"(RM0090 table 10 allows {WS_LIMIT_HZ[min(self.flash_latency, 5)] / 1e6:g} MHz)"
            )

    # -- registers ----------------------------------------------------------------------------

    def read(self, off: int) -> int:
        if off == 0x00:
            return self.cr
        if off == 0x04:
            return self.pllcfgr
        if off == 0x08:
            return (self.cfgr & ~0xC) | (self.sws << 2)
        if off == 0x20:
            return self.apb1rstr
        if off in self.enr:
            return self.enr[off]
        return super().read(off)

    def write(self, off: int, value: int) -> None:
        now = self.tb.now
        if off == 0x00:
            old = self.cr
            keep = 0x03 | (1 << 17) | (1 << 25)  # HSION/HSIRDY kept on, ready bits by hardware
            self.cr = (value & ~keep & 0xFFFFFFFF) | (old & keep) | 1
            if value >> 16 & 1 and not old >> 16 & 1 and not self.hse_dead:
                self.hse_ready_at = now + HSE_STARTUP_S
            if not value >> 16 & 1:
                if self.sws == 1 or (self.sws == 2 and self.pllcfgr >> 22 & 1):
                    raise ModelError("HSE switched off while it clocks the system")
                self.cr &= ~(1 << 17)
                self.hse_ready_at = None
            if value >> 24 & 1 and not old >> 24 & 1:
                why = self._pll_ok()
                src_ready = not self.pllcfgr >> 22 & 1 or self.cr >> 17 & 1
                if why is None and src_ready:
                    self.pll_ready_at = now + PLL_LOCK_S
            if not value >> 24 & 1:
                if self.sws == 2:
                    raise ModelError("PLL switched off while it clocks the system")
                self.cr &= ~(1 << 25)
                self.pll_ready_at = None
        elif off == 0x04:
            if self.cr >> 24 & 1:
                raise ModelError("PLLCFGR written while the PLL is on")
            self.pllcfgr = value
        elif off == 0x08:
            self.cfgr = value
            self.sws_at = now + SWITCH_S
        elif off == 0x20:
            if value >> 21 & 1:
                self.on_reset_i2c()
            self.apb1rstr = value
        elif off in self.enr:
            self.enr[off] = value
        else:
            super().write(off, value)


class Flash(Peripheral):
    """FLASH_ACR: LATENCY (2:0), PRFTEN, ICEN, DCEN; the latency is checked at each switch."""

    name = "FLASH"
    base = 0x40023C00

    def __init__(self, rcc: Rcc):
        self.rcc = rcc
        self.reset()

    def reset(self) -> None:
        self.acr = 0
        self.rcc.flash_latency = 0

    def read(self, off: int) -> int:
        if off == 0x00:
            return self.acr
        return super().read(off)

    def write(self, off: int, value: int) -> None:
        if off != 0x00:
            super().write(off, value)
        self.acr = value & 0x1F07
        self.rcc.flash_latency = value & 7
        self.rcc.check_flash(self.rcc.hclk())  # fewer wait states under a fast clock


class Pwr(Peripheral):
    """PWR_CR: the regulator scale (VOS, bit 14) is kept; the F405 resets to scale 1."""

    name = "PWR"
    base = 0x40007000

    def reset(self) -> None:
        self.cr = 0x4000

    def read(self, off: int) -> int:
        return self.cr if off == 0 else super().read(off)

    def write(self, off: int, value: int) -> None:
        if off != 0:
            super().write(off, value)
        self.cr = value
