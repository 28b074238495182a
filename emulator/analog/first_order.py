"""Exact discretisation of a first-order lag ``tau·dy/dt + y = gain·u(t)``.

Between two calls the input is either linear from the previous to the new value
(``hold="linear"``: first-order hold, exact for piecewise-linear inputs) or held at the new value
over the whole interval (``hold="step"``: the input stepped right after the previous call).
Either way the response is exact for any step size, so callers may sample at any rate.
A NaN/inf input is counted in ``bad_inputs`` and replaced by the previous input.
"""

from __future__ import annotations

import math


_expm1 = math.expm1


class FirstOrderLag:
    """A first-order low-pass; ``update(t_s, u)`` returns y(t_s) for non-decreasing ``t_s``."""

    __slots__ = ("tau_s", "gain", "_hold", "_step", "bad_inputs", "_t_s", "_u", "_y")

    def __init__(self, tau_s: float, gain: float = 1.0, hold: str = "linear") -> None:
        if not tau_s > 0.0:
            raise ValueError(f"tau_s must be > 0, not {tau_s!r}")
        if hold not in ("linear", "step"):
            raise ValueError(f"hold must be 'linear' or 'step', not {hold!r}")
        self.tau_s, self.gain, self.hold = float(tau_s), float(gain), hold
        self.bad_inputs = 0          # NaN/inf inputs seen (each replaced by the previous input)
        self._t_s: float | None = None
        self._u = 0.0
        self._y = 0.0

    @property
    def hold(self) -> str:
        """``"linear"`` (first-order hold) or ``"step"``."""
        return self._hold

    @hold.setter
    def hold(self, hold: str) -> None:
        self._hold = hold
        self._step = hold == "step"

    def reset(self, t_s: float, u: float, y: float | None = None) -> None:
        """Restart at ``t_s`` with input ``u`` and output ``y`` (default: settled, gain·u)."""
        self._t_s, self._u = float(t_s), float(u)
        self._y = self.gain * self._u if y is None else float(y)

    @property
    def output(self) -> float:
        return self._y

    def update(self, t_s: float, u: float) -> float:
        """Advance to ``t_s`` where the input is ``u``; the first call starts settled."""
        if u - u != 0.0:                            # not math.isfinite(u): NaN or inf
            self.bad_inputs += 1
            u = self._u
        t0 = self._t_s
        if t0 is None:
            self.reset(t_s, u)
            return self._y
        h = t_s - t0
        if h < 0.0:
            raise ValueError(f"time went backwards: {t_s} < {t0}")
        y = self._y
        if h > 0.0:
            k, x = self.gain, h / self.tau_s
            rise = -_expm1(-x)                      # 1 - e^(-h/tau), accurate for small h
            if self._step:
                y += (k * u - y) * rise
            else:                                   # exact response to a ramp u0 -> u
                u0 = self._u
                y = y * (1.0 - rise) + k * u0 * rise + k * (u - u0) * (1.0 - rise / x)
            self._y = y
        self._t_s = t_s
        self._u = u if u.__class__ is float else float(u)
        return y
