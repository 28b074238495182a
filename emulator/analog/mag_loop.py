"""Magnetometer front end per axis: flip-coil offset cancellation and compensation PI loop.

Thesis §7.3.1, digest §8.1. The MR bridge (16 (mV/V)/(kA/m), 80 mV/(kA/m) at 5 V) is flipped
set/reset by coil pulses at 971 Hz [7.3]; synchronous demodulation gives
((S·H + V_off) - (-S·H + V_off))/2 = S·H [7.1-7.2], so the bridge offset (up to ±1.5 mV) cancels.
What survives is modelled as a residual: a fraction ``flip_residual`` (drawn within ±1 %) of the
bridge offset (set/reset asymmetry) plus the demodulator/integrator op-amp offset (drawn within
±1 mV) referred back through the pre-amp gain A = 100. With ``flip=False`` the whole bridge
offset stays (a DC chain without set/reset, for comparison). The loop bandwidth (≈ 10 Hz) is far
below the flip rate, so the flip is modelled by its averaged effect (no 971 Hz ripple).

The PI loop [7.10-7.13] (sensor S, pre-amp A, integrator 4.4 ms, transconductance P = -1/680 A/V,
coil T = 22 A/m per mA) closes to a first-order lag of time constant
τ = 4.4 ms / (S·A·|P|·T) = 17 ms (58.8235 1/s) with DC gain 680/22000 V per A/m, independent of
S: a 20 A/m step gives 0.61818·(1 - e^(-58.8235 t)) V. The output is centred on V_ref = 1.65 V:
V = 1.65 V + H·680/22000 V, clipped to 0..3.3 V: ±50 A/m → 3.1955 V / 104.5 mV (the thesis
prints 3.198 V / 105.6 mV, within 2.5 mV of the formula — rounding; the formula is used, as in
protocol_spec's scale factors).
The lag is integrated exactly between calls (first-order hold by default: the field is taken
as piecewise linear between calls; ``hold="step"`` for piecewise constant).
"""

from __future__ import annotations

from emulator.analog.first_order import FirstOrderLag
from emulator.seeding import rng

FLIP_HZ = 971.0
SENSITIVITY_V_PER_APM_PER_V = 16e-3 / 1000.0     # 16 (mV/V)/(kA/m)
PREAMP_GAIN = 100.0
INTEGRATOR_S = 4.4e-3
TRANSCONDUCTANCE_A_PER_V = 1.0 / 680.0           # |P|
COIL_APM_PER_A = 22_000.0                        # 22 A/m per mA
GAIN_V_PER_APM = 680.0 / 22_000.0
VREF_V = 1.65
BRIDGE_OFFSET_MAX_V = 1.5e-3
FLIP_RESIDUAL_MAX = 0.01
AMP_OFFSET_MAX_V = 1.0e-3


class MagAxisLoop:
    """One axis; ``output_v(t_s, field_apm)`` is the voltage at its ADC pin."""

    def __init__(self, seed: int, axis: str = "x", *, flip: bool = True, hold: str = "linear",
                 bridge_supply_v: float = 5.0, adc_top_v: float = 3.3) -> None:
        r = rng(seed, f"mag_{axis}/offsets")
        self.bridge_offset_v = float(r.uniform(-BRIDGE_OFFSET_MAX_V, BRIDGE_OFFSET_MAX_V))
        self.flip_residual = float(r.uniform(-FLIP_RESIDUAL_MAX, FLIP_RESIDUAL_MAX))
        self.amp_offset_v = float(r.uniform(-AMP_OFFSET_MAX_V, AMP_OFFSET_MAX_V))
        self.flip = flip
        self.adc_top_v = adc_top_v
        self.vref_v = VREF_V
        self.sensitivity_v_per_apm = SENSITIVITY_V_PER_APM_PER_V * bridge_supply_v
        self._lag = FirstOrderLag(self.tau_s, GAIN_V_PER_APM, hold)

    @property
    def tau_s(self) -> float:
        """Closed-loop time constant τ = Ti/(S·A·|P|·T) (17 ms at S = 80 mV/(kA/m))."""
        loop = self.sensitivity_v_per_apm * PREAMP_GAIN * TRANSCONDUCTANCE_A_PER_V * COIL_APM_PER_A
        return INTEGRATOR_S / loop

    @property
    def offset_apm(self) -> float:
        """The field error the residual offsets cause (the loop nulls S·H_err + V_residual)."""
        bridge = self.bridge_offset_v * (self.flip_residual if self.flip else 1.0)
        return (bridge + self.amp_offset_v / PREAMP_GAIN) / self.sensitivity_v_per_apm

    @property
    def bad_inputs(self) -> int:
        """NaN/inf inputs seen (each replaced by the previous input)."""
        return self._lag.bad_inputs

    def reset(self, t_s: float, field_apm: float = 0.0, settled: bool = True) -> None:
        """Restart the loop at ``t_s``: settled at ``field_apm`` or with the coil current at 0."""
        self._lag.reset(t_s, field_apm + self.offset_apm, None if settled else 0.0)

    def output_v(self, t_s: float, field_apm: float) -> float:
        """ADC-pin voltage at ``t_s`` (non-decreasing) for the field ``field_apm`` (A/m) then."""
        # + self.offset_apm, written out (one call fewer per conversion; the same arithmetic)
        bridge = self.bridge_offset_v * (self.flip_residual if self.flip else 1.0)
        offset = (bridge + self.amp_offset_v / PREAMP_GAIN) / self.sensitivity_v_per_apm
        y = self._lag.update(t_s, field_apm + offset)
        v = self.vref_v + y
        return 0.0 if v < 0.0 else self.adc_top_v if v > self.adc_top_v else v


class MagLoops:
    """The three axes x, y, z of the board (each with its own seeded offsets)."""

    def __init__(self, seed: int, **kwargs) -> None:
        self.axes = tuple(MagAxisLoop(seed, a, **kwargs) for a in "xyz")

    def output_v(self, t_s: float, field_b_apm: tuple[float, float, float]) -> tuple[float, float, float]:
        x, y, z = self.axes
        return (x.output_v(t_s, field_b_apm[0]), y.output_v(t_s, field_b_apm[1]),
                z.output_v(t_s, field_b_apm[2]))
