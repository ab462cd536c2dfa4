"""What every model shares: the time base, the register-block interface, `ModelError`."""

from __future__ import annotations


class ModelError(RuntimeError):
    """The firmware did something the models do not allow (an unmodelled register, an access
    the chip would fault on, a clock out of range): the run stops, naming it."""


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
