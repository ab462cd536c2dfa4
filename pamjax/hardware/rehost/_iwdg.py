"""The independent watchdog (RM0090 section 19) on the LSI (32 kHz typical, `LSI_HZ`).

KR 0xCCCC starts it (and the LSI; it cannot be stopped), 0x5555 unlocks PR and RLR, 0xAAAA
reloads the counter from RLR; the counter counts down at LSI / (4 * 2^PR) and a reset follows
when it reaches 0. PVU and RVU in SR stay set for 5 LSI periods after a PR or RLR write, while
the value crosses into the LSI domain. `on_expire` resets the chip.
"""

from __future__ import annotations

from ._bus import Peripheral, Timebase

LSI_HZ = 32e3
SYNC_PERIODS = 5


class Iwdg(Peripheral):
    name = "IWDG"
    base = 0x40003000

    def __init__(self, tb: Timebase, on_expire):
        self.tb, self.on_expire = tb, on_expire
        self.reset()

    def reset(self) -> None:
        self.pr, self.rlr = 0, 0xFFF
        self.unlocked = False
        self.running = False
        self.expire_at = None
        self.sync_until = {0: None, 1: None}  # PVU, RVU
        self.refreshes = 0

    def _tick_s(self) -> float:
        return 4 * 2 ** min(self.pr, 6) / LSI_HZ

    def _reload(self) -> None:
        self.expire_at = self.tb.now + (self.rlr + 1) * self._tick_s()

    def next_event(self) -> float | None:
        return self.expire_at if self.running else None

    def update(self) -> None:
        if self.running and self.tb.now >= self.expire_at:
            self.on_expire()

    def read(self, off: int) -> int:
        if off == 0x0C:
            now = self.tb.now
            return sum(1 << b for b, t in self.sync_until.items() if t is not None and now < t)
        if off in (0x04, 0x08):
            return self.pr if off == 0x04 else self.rlr
        if off == 0x00:
            return 0
        return super().read(off)

    def write(self, off: int, value: int) -> None:
        value &= 0xFFFF
        if off == 0x00:
            self.unlocked = value == 0x5555
            if value == 0xCCCC and not self.running:
                self.running = True
                self._reload()
            elif value == 0xAAAA:
                self.refreshes += 1
                if self.running:
                    self._reload()
        elif off in (0x04, 0x08):
            if not self.unlocked:
                return  # write-protected
            if off == 0x04:
                self.pr = value & 7
            else:
                self.rlr = value & 0xFFF
            self.sync_until[0 if off == 0x04 else 1] = self.tb.now + SYNC_PERIODS / LSI_HZ
        else:
            super().write(off, value)
