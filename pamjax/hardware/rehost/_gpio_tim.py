"""GPIO ports A-C and TIM3 (RM0090 sections 8 and 18), as far as the pins drive the rig.

`Gpio.level(port, pin)` is what the pin does to the outside: an output drives ODR (push-pull,
or open drain: only low), an alternate function gives the peripheral's signal (`af_source`),
and an input or analog pin floats, so the board's pull-down (or pull-up) resistor decides.
`Tim3.duty()` is channel 1's PWM duty (mode 1, CCR1 / (ARR + 1), preload applied at update
events), 0 while the counter or the channel is off. `pin_duty()` combines the two: the valve
input's mean voltage as a fraction of 3.3 V (the RC filter's average).
"""

from __future__ import annotations

from ._bus import ModelError, Peripheral

PORTS = "ABC"
MODER_RESET = {"A": 0xA8000000, "B": 0x00000280, "C": 0}
PUPDR_RESET = {"A": 0x64000000, "B": 0x00000100, "C": 0}
OSPEEDR_RESET = {"A": 0, "B": 0x000000C0, "C": 0}


class GpioPort(Peripheral):
    def __init__(self, port: str, on_change):
        self.port = port
        self.name = f"GPIO{port}"
        self.base = 0x40020000 + 0x400 * PORTS.index(port)
        self.on_change = on_change
        self.idr = None  # the board's view of the pins' levels: port -> IDR
        self.reset()

    def reset(self) -> None:
        p = self.port
        self.regs = {0x00: MODER_RESET[p], 0x04: 0, 0x08: OSPEEDR_RESET[p], 0x0C: PUPDR_RESET[p],
                     0x14: 0, 0x20: 0, 0x24: 0}  # fmt: skip

    def mode(self, pin: int) -> int:
        return (self.regs[0x00] >> (2 * pin)) & 3

    def af(self, pin: int) -> int:
        return (self.regs[0x20 + 4 * (pin // 8)] >> (4 * (pin % 8))) & 0xF

    def read(self, off: int) -> int:
        if off == 0x10:  # IDR
            return self.idr(self.port) if self.idr else 0
        if off == 0x18:
            return 0  # BSRR reads 0
        if off in self.regs:
            return self.regs[off]
        return super().read(off)

    def write(self, off: int, value: int) -> None:
        if off == 0x18:  # BSRR: set bits 15:0, reset bits 31:16 (set wins)
            odr = (self.regs[0x14] & ~(value >> 16)) | (value & 0xFFFF)
            self.regs[0x14] = odr & 0xFFFF
        elif off == 0x10:
            raise ModelError(f"{self.name}: write to IDR")
        elif off in self.regs:
            self.regs[off] = value & (0xFFFF if off in (0x04, 0x14) else 0xFFFFFFFF)
        else:
            super().write(off, value)
        self.on_change()


class Gpio:
    """The three ports and the board's external resistors on the pins the rig uses."""

    def __init__(self, on_change, pulls: dict[tuple[str, int], int]):
        self.ports = {p: GpioPort(p, on_change) for p in PORTS}
        self.pulls = pulls  # (port, pin) -> level an external resistor gives a floating pin
        self.af_source = {}  # (port, pin, af) -> callable giving the peripheral's output

    def level(self, port: str, pin: int):
        """1, 0, or a float in (0, 1): a PWM duty from an alternate function."""
        g = self.ports[port]
        mode = g.mode(pin)
        open_drain = g.regs[0x04] >> pin & 1
        if mode == 1:
            high = g.regs[0x14] >> pin & 1
            return self._pulled(port, pin) if open_drain and high else high
        if mode == 2:
            source = self.af_source.get((port, pin, g.af(pin)))
            return source() if source else self._pulled(port, pin)
        return self._pulled(port, pin)

    def _pulled(self, port: str, pin: int) -> int:
        if (port, pin) in self.pulls:
            return self.pulls[(port, pin)]
        pupd = (self.ports[port].regs[0x0C] >> (2 * pin)) & 3
        return {1: 1, 2: 0}.get(pupd, 0)  # floating: read as low


class Tim3(Peripheral):
    """TIM3 as an up-counting PWM on channel 1 (CR1.CEN, ARR and CCR1 with preload, PSC, EGR.UG,
    CCMR1.OC1M = 110 PWM mode 1, CCER.CC1E and CC1P)."""

    name = "TIM3"
    base = 0x40000400

    def __init__(self, on_change):
        self.on_change = on_change
        self.reset()

    def reset(self) -> None:
        self.regs = {o: 0 for o in (0x00, 0x04, 0x08, 0x0C, 0x10, 0x18, 0x1C, 0x20, 0x24, 0x28,
                                    0x2C, 0x34, 0x38, 0x3C, 0x40)}  # fmt: skip
        self.regs[0x2C] = 0xFFFF
        self.active = {"arr": 0xFFFF, "ccr1": 0, "psc": 0}  # shadow registers

    def read(self, off: int) -> int:
        if off in self.regs:
            return self.regs[off]
        return super().read(off)

    def write(self, off: int, value: int) -> None:
        if off == 0x14:  # EGR.UG: the update event loads the shadow registers
            if value & 1:
                self._update_event()
        elif off in self.regs:
            self.regs[off] = value & 0xFFFF
            cr1 = self.regs[0x00]
            if off == 0x2C and not cr1 >> 7 & 1:  # ARR without ARPE: immediate
                self.active["arr"] = value & 0xFFFF
            if off == 0x34 and not self.regs[0x18] >> 3 & 1:  # CCR1 without OC1PE: immediate
                self.active["ccr1"] = value & 0xFFFF
        else:
            super().write(off, value)
        self.on_change()

    def _update_event(self) -> None:
        self.active = {"arr": self.regs[0x2C], "ccr1": self.regs[0x34], "psc": self.regs[0x28]}

    def period_update(self) -> None:
        """Counter overflow (each PWM period while CEN): preloaded values take effect. The PWM
        periods (tens of microseconds) are far shorter than anything sampled, so the model
        applies them at the next sample of the output."""
        if self.regs[0x00] & 1:
            self._update_event()

    def duty(self) -> float:
        cr1, ccmr1, ccer = self.regs[0x00], self.regs[0x18], self.regs[0x20]
        if not cr1 & 1 or not ccer & 1:
            return 0.0
        self.period_update()
        oc1m = (ccmr1 >> 4) & 7
        arr, ccr = self.active["arr"], self.active["ccr1"]
        if oc1m == 6:
            d = min(ccr, arr + 1) / (arr + 1)
        elif oc1m == 7:
            d = 1.0 - min(ccr, arr + 1) / (arr + 1)
        elif oc1m == 5:
            d = 1.0
        else:
            d = 0.0
        return 1.0 - d if ccer >> 1 & 1 else d
