"""The board's supply rails: 9 V, 5 V and 3.3 V with a static error and white noise.

Thesis §7 / digest §2: regulator outputs (5 ± 0.05) V + w(t)·30 µV and (3.3 ± 0.033) V +
w(t)·136 µV, w unit white noise. The 9 V rail is not specified; we choose a 78L09-class
regulator: (9 ± 0.45) V (±5 %) + w(t)·60 µV. The static error is drawn uniformly within the
tolerance at every power-up (``power_cycle``; the n-th power-up of a seed is repeatable); the
noise is a fresh N(0, σ²) sample per reading, except that readings of one rail at the same
``t_s`` return the same value (the gyros and the ADC see one voltage at one instant).
``tolerance=False`` and ``noise=False``: ideal supplies (the perfect grade). ``droop_v`` (the
``rail_droop`` fault hook): volts each rail sags below its static value.
"""

from __future__ import annotations

import numpy as np

from emulator.seeding import rng

NOMINAL_V = {"v9": 9.0, "v5": 5.0, "v3v3": 3.3}
TOLERANCE_V = {"v9": 0.45, "v5": 0.05, "v3v3": 0.033}
NOISE_V_RMS = {"v9": 60e-6, "v5": 30e-6, "v3v3": 136e-6}
_ORDER = ("v9", "v5", "v3v3")
_NOISE = tuple(NOISE_V_RMS[name] for name in _ORDER)
_BLOCK = 4096


def _reader(i: int, per_ns: bool = False):
    """The reading of rail ``_ORDER[i]`` at ``t_s`` (``per_ns``: at ``t_ns``, t_s = t_ns / 1e9):
    the same value at the same instant, else the static value less the droop plus the next row
    of the noise block (that rail's column). One function per rail (the ADC's V_ref is read at
    every conversion)."""
    name = _ORDER[i]
    noise_v = _NOISE[i]

    def read(self: "Rails", t: float) -> float:
        t_s = t / 1_000_000_000 if per_ns else t
        last_t = self._last_t
        if last_t[i] == t_s:
            return self._last_v[i]
        value = self.static_v[name] - self.droop_v[name]     # (dicts: faults change them)
        if self.noise:
            k = self._next
            rows = self._rows                # the block, flat: row k's rail i at 3 k + i
            if k >= self._rows_n:
                rows = self._refill()
                k = 0
            value += noise_v * rows[3 * k + i]
            self._next = k + 1
        last_t[i] = t_s
        self._last_v[i] = value
        return value

    read.__name__ = read.__qualname__ = _ORDER[i] + ("_at_ns" if per_ns else "")
    read.__doc__ = f"The {name} rail at {'t_ns' if per_ns else 't_s'}, V."
    return read


class Rails:
    """Seeded rail voltages; ``v5(t_s)``, ``v3v3(t_s)``, ``v9(t_s)`` in volts."""

    def __init__(self, seed: int, *, noise: bool = True, tolerance: bool = True) -> None:
        self.seed = int(seed)
        self.noise = noise
        self.tolerance = tolerance      # False: every rail exactly nominal (an ideal supply)
        self._static_rng = rng(self.seed, "rails/static")
        self._noise_rng = rng(self.seed, "rails/noise")
        self._rows: list[float] = []                # the current noise block, as plain floats
        self._rows_n = 0                            # ... its rows (3 values each)
        self._next = 0
        self._last_t: list[float | None] = [None, None, None]    # per rail (_ORDER): last t_s ...
        self._last_v = [0.0, 0.0, 0.0]                           # ... and the value read then
        self.power_ups = 0
        self.static_v: dict[str, float] = {}
        self.droop_v: dict[str, float] = dict.fromkeys(_ORDER, 0.0)
        self.power_cycle()

    def power_cycle(self) -> None:
        """A new power-up: draw each rail's static error within its tolerance."""
        draw = self._static_rng.uniform(-1.0, 1.0, size=3)
        self.static_v = {name: NOMINAL_V[name] + (TOLERANCE_V[name] * float(d) if self.tolerance else 0.0)
                         for name, d in zip(_ORDER, draw)}
        self._last_t = [None, None, None]
        self.power_ups += 1

    def _read(self, i: int, t_s: float) -> float:
        """Rail ``_ORDER[i]`` at ``t_s``: every new reading takes the next row of the noise block
        (and that rail's column of it)."""
        return (self.v9, self.v5, self.v3v3)[i](t_s)

    def _refill(self) -> list[float]:
        block = self._noise_rng.standard_normal((_BLOCK, 3))
        self._rows = block.ravel().tolist()
        self._rows_n = block.shape[0]
        self._next = 0
        return self._rows

    v9 = _reader(0)
    v5 = _reader(1)
    v3v3 = _reader(2)
    v3v3_at_ns = _reader(2, per_ns=True)
