"""The emulated board: netlist, buses, MCU peripherals, parts, analog front ends, sensors, GPS.

    board = Board(BoardConfig(seed=1, sensors=suite, gps=receiver))
    board.power_on(firmware.boot)      # boot(hal) runs at the next run_until
    board.sched.run_until(10 * NS_PER_S)
    board.uart1.send_from_host(cmd_bytes); link.write(board.uart1.drain_tx())

``board.hal`` implements ``firmware.hal.Hal`` structurally (the emulator never imports the
firmware). Time: the scheduler's virtual ns is the world's time (``t_s`` of the SensorSource and
the GPS); the board clock (``hal.clock.ticks_us``) counts from the last power-on. A software
reset (``hal.reset()``) reboots after the running callback returns and keeps the clock; parts
keep their state (their supply stays on). ``power_cycle()`` restarts everything.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from emulator.bus.chip_select import DecoderSelect, PinSelect
from emulator.bus.spi_bus import SlotRuntime, SpiBus
from emulator.bus.trace import TraceRecorder
from emulator.clock import NS_PER_S, Scheduler
from emulator.mcu.adc import AdcChannel
from emulator.mcu.cpu import FCY_HZ, Cpu
from emulator.mcu.gpio import BoardClock, EdgeCapture, HwTimer, Pin
from emulator.mcu.output_compare import OutputCompare
from emulator.mcu.spi import SpiMaster
from emulator.mcu.uart import Uart
from emulator.netlist import Netlist, SlotSpec, load as load_netlist
from emulator.sensors.api import SensedInputs, SensorSource
from emulator.servo.path import ServoPath
from emulator.servo.rc_input import SERVO_CHANNELS, RcInput

TIMER_INDICES = (1, 2, 3, 4, 5)       # dsPIC30F Timer1..Timer5
ADC_CHANNELS = ("mag_x", "mag_y", "mag_z", "pitot", "rail_5v", "rail_9v")
RAIL_5V_DIVIDER = 0.5                 # 5 V rail through a 1/2 divider into the ADC
RAIL_9V_DIVIDER = 1.0 / 3.3           # 9 V rail through a 1/3.3 divider


def _default_factories(flash_path: str | None) -> dict[str, Callable[[SlotSpec], object]]:
    from emulator.parts.adi_adis16100 import Adi_ADIS16100
    from emulator.parts.st_lis3lv02dq import St_LIS3LV02DQ
    from emulator.parts.st_m25p64 import St_M25P64
    from emulator.parts.vti_scp1000 import Vti_SCP1000

    return {
        "adis16100": lambda s: Adi_ADIS16100(s.name),
        "lis3lv02dq": lambda s: St_LIS3LV02DQ(s.name),
        "scp1000": lambda s: Vti_SCP1000(s.name),
        "m25p64": lambda s: St_M25P64(flash_path, name=s.name),
    }


@dataclass
class BoardConfig:
    seed: int = 1
    netlist: str | Netlist | None = None            # variant name, file, text or Netlist
    sensors: SensorSource | None = None             # default: ScriptedSensors() at rest
    gps: Any | None = None                          # emulator.gps.api.GpsReceiver
    fcy_hz: int = FCY_HZ
    host_baud: float | None = 115200.0              # the PC's rate on UART1 (None: follows ours)
    gps_out_baud: float | None = None               # whoever listens on the GPS-out connector
    tx_buffer_bytes: int = 2048
    trace_transactions: int = 10_000               # 0: count transactions, keep none
    waveforms: bool = False                         # keep pin edges for VCD export
    flash_path: str | None = None
    part_factories: dict[str, Callable[[SlotSpec], object]] | None = None
    sensor_refresh_ns: int = 1_000_000              # refresh part inputs at most once per 1 ms
    rail_noise: bool = True
    ideal_supply: bool = False                      # rails exactly nominal, no noise (perfect grade)
    rc: Any | None = None                           # emulator.servo.rc_input.RcPattern (None: default)
    extra: dict[str, Any] = field(default_factory=dict)


class BoardHal:
    """The object handed to ``Firmware.boot``: every member of ``firmware.hal.Hal``."""

    def __init__(self, board: Board) -> None:
        self._board = board
        self.spi1 = board.spi1_master
        self.spi2 = board.spi2_master
        self.cs1 = board.pins["cs1"]
        self.cs2 = board.pins["cs2"]
        self.dec_a0 = board.pins["dec_a0"]
        self.dec_a1 = board.pins["dec_a1"]
        self.dec_a2 = board.pins["dec_a2"]
        self.pressure_drdy = board.pins["pressure_drdy"]
        self.servo = tuple(board.oc)                # OC1..OC4 (PWM) → mux B inputs
        self.mux_select = board.pins["mux_select"]  # PWM decoder output (True: dsPIC drives)
        self.adc = board.adc
        self.uart1 = board.uart1
        self.uart2 = board.uart2
        self.uart_gps_out = board.uart_gps_out
        self.pps = board.pps
        self.clock = board.clock

    def timer(self, index: int) -> HwTimer:
        try:
            return self._board.timers[index]
        except (KeyError, TypeError):
            raise ValueError(f"no timer {index!r}: the dsPIC30F has timers "
                             f"{TIMER_INDICES[0]}..{TIMER_INDICES[-1]}") from None

    def post(self, callback: Callable[[], None]) -> None:
        self._board.cpu.interrupt(callback)

    def reset(self) -> None:
        self._board.cpu.request_reset()

    def reset_cause(self) -> int:
        return self._board.reset_cause_code

    @property
    def persistent(self) -> dict[str, Any]:
        return self._board.persistent_ram


class Board:
    """One emulated board on its own scheduler."""

    def __init__(self, config: BoardConfig | None = None, *, sched: Scheduler | None = None) -> None:
        from emulator.analog.mag_loop import MagLoops
        from emulator.analog.pitot import PitotFrontEnd
        from emulator.analog.rails import Rails
        from emulator.sensors.scripted import ScriptedSensors

        cfg = config or BoardConfig()
        self.config = cfg
        self.sched = sched or Scheduler()
        self.cpu = Cpu(self.sched, cfg.fcy_hz)
        self.cpu.set_reset_hook(self._software_reset)
        self.netlist = load_netlist(cfg.netlist)
        self.recorder = TraceRecorder(cfg.trace_transactions, waveforms=cfg.waveforms)
        self.sensors: SensorSource = cfg.sensors if cfg.sensors is not None else ScriptedSensors()
        self.rails = Rails(cfg.seed, noise=cfg.rail_noise and not cfg.ideal_supply,
                           tolerance=not cfg.ideal_supply)
        self.mag = MagLoops(cfg.seed)
        self.pitot = PitotFrontEnd(cfg.seed)
        self._epoch_ns = self.sched.now_ns
        self.reset_cause_code = 0
        #: the MCU's persistent RAM (firmware.hal.Hal.persistent): cleared only by power-on
        self.persistent_ram: dict[str, Any] = {}
        self._boot: Callable[[Any], None] | None = None
        self._inputs: SensedInputs | None = None
        self._inputs_t_ns = -(1 << 62)
        self._supply_v = (5.0, 3.3)
        self._refresh_ns = int(cfg.sensor_refresh_ns)
        self.resets = {"power_on": 0, "software": 0}

        # buses and parts
        self.spi1_bus = SpiBus("spi1", self.recorder, self._before_select)
        self.spi2_bus = SpiBus("spi2", self.recorder, self._before_select)
        factories = cfg.part_factories or _default_factories(cfg.flash_path)
        self.parts: dict[str, object] = {}
        self._updaters: dict[str, Callable[[object, SensedInputs, float], None]] = {}
        self._updated: dict[str, SensedInputs | None] = {}
        self._supply_index: dict[str, int] = {}
        for spec in self.netlist.slots:
            if spec.part == "none":
                continue
            if spec.part not in factories:
                raise ValueError(f"no model for part {spec.part!r} (netlist slot {spec.name})")
            part = factories[spec.part](spec)
            self.parts[spec.name] = part
            self._updaters[spec.name] = _updater_for(spec, part)
            self._supply_index[spec.name] = 0 if spec.supply_v > 4.0 else 1   # 5 V or 3.3 V domain
            self._updated[spec.name] = None
            if hasattr(part, "refresh_inputs"):      # a part that samples its inputs by itself
                part.refresh_inputs = self._refresher(spec.name, part)
            bus = self.spi1_bus if spec.bus == "spi1" else self.spi2_bus
            idx = spec.index if spec.index is not None else 0
            bus.attach(idx, SlotRuntime(spec, part, via_decoder=spec.index is not None))

        # MCU
        s = self.sched
        self.spi1_master = SpiMaster("spi1", self.cpu, self.spi1_bus)
        self.spi2_master = SpiMaster("spi2", self.cpu, self.spi2_bus)
        self.cs1_path = PinSelect(self.spi1_bus, self.recorder, "spi1_cs_n")
        self.cs2_path = DecoderSelect(self.spi2_bus, self.recorder)
        self.decoder = self.cs2_path.decoder
        self.oc = [OutputCompare(i, self.cpu) for i in range(1, SERVO_CHANNELS + 1)]
        self.rc = RcInput(cfg.rc)
        self.servo = ServoPath(s, self.rc, self.oc)
        self._servo_started = False
        self.pins: dict[str, Pin] = {
            "cs1": Pin("cs1", s, level=True, on_change=self.cs1_path.on_change, cpu=self.cpu),
            "cs2": Pin("cs2", s, level=True, on_change=self.cs2_path.enable_edge(), cpu=self.cpu),
            "dec_a0": Pin("dec_a0", s, level=False, on_change=self.cs2_path.address_line(0), cpu=self.cpu),
            "dec_a1": Pin("dec_a1", s, level=False, on_change=self.cs2_path.address_line(1), cpu=self.cpu),
            "dec_a2": Pin("dec_a2", s, level=False, on_change=self.cs2_path.address_line(2), cpu=self.cpu),
            "pressure_drdy": Pin("pressure_drdy", s, level=False, source=self._drdy_source()),
            "mux_select": Pin("mux_select", s, level=False, source=self.servo.mux_select_pin),
        }
        if cfg.waveforms:
            self.recorder.declare_lines(self.servo.vcd_signals(), self.servo.vcd_edges)
        self.clock = BoardClock(self.cpu, self._epoch_ns)
        self.pps = EdgeCapture(self.cpu, lambda: self._epoch_ns)
        self.timers = {i: HwTimer(i, self.cpu) for i in TIMER_INDICES}
        self.adc: dict[str, AdcChannel] = {
            name: AdcChannel(name, self.cpu, fn, self.rails.v3v3_at_ns)
            for name, fn in (("mag_x", self._mag_source(0)),
                             ("mag_y", self._mag_source(1)),
                             ("mag_z", self._mag_source(2)),
                             ("pitot", self._pitot_v),
                             ("rail_5v", lambda t: self.rails.v5(t / NS_PER_S) * RAIL_5V_DIVIDER),
                             ("rail_9v", lambda t: self.rails.v9(t / NS_PER_S) * RAIL_9V_DIVIDER))
        }
        gps_baud = float(getattr(cfg.gps, "baudrate", 9600)) if cfg.gps is not None else None
        self.uart1 = Uart("uart1", self.cpu, tx_capacity=cfg.tx_buffer_bytes, peer_baud=cfg.host_baud)
        self.uart2 = Uart("uart2", self.cpu, tx_capacity=cfg.tx_buffer_bytes, peer_baud=gps_baud)
        self.uart_gps_out = Uart("uart3", self.cpu, tx_capacity=cfg.tx_buffer_bytes,
                                 peer_baud=cfg.gps_out_baud)
        self.hal = BoardHal(self)
        self._gps_index = 0
        self.gps_epochs = 0
        self._gps_started = False

    # --------------------------------------------------------------- power
    def power_on(self, boot: Callable[[Any], None] | None) -> None:
        """Apply power: ``boot(hal)`` runs as firmware at the current virtual time (on the next
        ``run_until``); again after every software reset and power cycle."""
        self._boot = boot
        self._epoch_ns = self.clock.epoch_ns = self.sched.now_ns
        self.reset_cause_code = 0
        self.persistent_ram = {}
        self.resets["power_on"] += 1
        self._start_gps()
        if not self._servo_started:             # the RC receiver runs on its own power
            self._servo_started = True
            self.servo.start()
        self.sched.call_at(self.sched.now_ns, self._run_boot, self.cpu.generation)

    def power_cycle(self) -> None:
        """Power off and on now: parts, rails and sensors restart; the firmware boots again."""
        t = self.sched.now_ns
        self._reset_mcu()
        for part in self.parts.values():
            _power_cycle_part(part, t)
            if hasattr(part, "save") and getattr(part, "path", None):
                part.save()
        self.rails.power_cycle()
        self.sensors.power_cycle()
        self.servo.power_cycle()
        self._inputs = None
        self._inputs_t_ns = -(1 << 62)
        for k in self._updated:
            self._updated[k] = None
        self.power_on(self._boot)

    def external_reset(self, cause: int) -> None:
        """A watchdog (2) or brown-out (3) reset of the MCU now (parts keep their state);
        the firmware boots again and ``reset_cause()`` reports ``cause``."""
        if cause not in (1, 2, 3):
            raise ValueError("reset cause must be 1 (software), 2 (watchdog) or 3 (brown-out)")
        self._reset_mcu()
        self.reset_cause_code = cause
        self.resets["external"] = self.resets.get("external", 0) + 1
        self.sched.call_at(self.sched.now_ns, self._run_boot, self.cpu.generation)

    def save_flash(self) -> None:
        """Persist the flash to ``BoardConfig.flash_path`` (no-op without one)."""
        for part in self.parts.values():
            if hasattr(part, "save") and getattr(part, "path", None):
                part.save()

    def _run_boot(self, generation: int) -> None:
        if generation != self.cpu.generation or self._boot is None:
            return
        self.cpu.run_firmware(self._boot, self.hal)

    def _software_reset(self) -> None:
        self._reset_mcu()
        self.reset_cause_code = 1
        self.resets["software"] += 1
        self.sched.call_at(self.sched.now_ns, self._run_boot, self.cpu.generation)

    def _reset_mcu(self) -> None:
        self.cpu.clear_pending()
        for tm in self.timers.values():
            tm.deinit()
        for u in (self.uart1, self.uart2, self.uart_gps_out):
            u.reset()
        self.spi1_master.reset()
        self.spi2_master.reset()
        for oc in self.oc:
            oc.reset()
        self.pps.irq(None)
        for name in ("cs1", "cs2"):
            self.pins[name].reset(True)
        for name in ("dec_a0", "dec_a1", "dec_a2"):
            self.pins[name].reset(False)
        self.pins["pressure_drdy"].switch_to_input()
        self.pins["mux_select"].switch_to_input()

    # ------------------------------------------------------------ pins
    def _drdy_source(self) -> Callable[[int], bool]:
        for name, part in self.parts.items():
            if hasattr(part, "drdy"):
                return part.drdy  # type: ignore[attr-defined]
        return lambda t_ns: False

    # ---------------------------------------------------------- sensor inputs
    def inputs(self, t_ns: int) -> SensedInputs:
        """The SensorSource's outputs, refreshed at most once per ``sensor_refresh_ns``; the
        parts' supply voltages are sampled at the same instants."""
        if self._inputs is None or t_ns - self._inputs_t_ns >= self._refresh_ns:
            t_s = t_ns / NS_PER_S
            self._inputs = self.sensors.sense(t_s)
            self._inputs_t_ns = t_ns
            self._supply_v = (self.rails.v5(t_s), self.rails.v3v3(t_s))
        return self._inputs

    def _before_select(self, rt: SlotRuntime, t_ns: int) -> None:
        name = rt.name
        inp = self._inputs
        if inp is None or t_ns - self._inputs_t_ns >= self._refresh_ns:
            inp = self.inputs(t_ns)
        updated = self._updated
        if updated[name] is inp:
            return
        updated[name] = inp
        slave = rt.slave
        self._updaters[name](slave, inp, t_ns / NS_PER_S)
        if rt.has_supply:
            slave.supply_v = self._supply_v[self._supply_index[name]]

    def _refresher(self, name: str, part: object) -> Callable[[int], None]:
        """``part.refresh_inputs``: its physical inputs as of ``t_ns`` (the SCP1000 calls it when
        it completes a conversion, so each reading carries its own conversion's inputs rather
        than those of the last SPI access, up to 0.11 s older)."""
        def refresh(t_ns: int) -> None:
            inp = self.inputs(t_ns)
            if self._updated[name] is not inp:
                self._updated[name] = inp
                self._updaters[name](part, inp, t_ns / NS_PER_S)
        return refresh

    def _vref(self, t_ns: int) -> float:
        """The ADC's reference (the 3.3 V rail) at ``t_ns`` (the channels call
        ``rails.v3v3_at_ns``, the same reading in one call)."""
        return self.rails.v3v3(t_ns / NS_PER_S)

    def _mag_v(self, t_ns: int, axis: int) -> float:
        return self.mag.axes[axis].output_v(t_ns / NS_PER_S, self.inputs(t_ns).field_b_apm[axis])

    def _mag_source(self, axis: int) -> Callable[[int], float]:
        """``_mag_v(t_ns, axis)`` as one closure (the ADC calls it per conversion)."""
        output_v = self.mag.axes[axis].output_v

        def mag_v(t_ns: int) -> float:
            inp = self._inputs
            if inp is None or t_ns - self._inputs_t_ns >= self._refresh_ns:
                inp = self.inputs(t_ns)
            return output_v(t_ns / NS_PER_S, inp.field_b_apm[axis])
        return mag_v

    def _pitot_v(self, t_ns: int) -> float:
        t_s = t_ns / NS_PER_S
        inp = self._inputs
        if inp is None or t_ns - self._inputs_t_ns >= self._refresh_ns:
            inp = self.inputs(t_ns)
        return self.pitot.output_v(t_s, inp.diff_pressure_pa, self.rails.v5(t_s))

    # ------------------------------------------------------------------- GPS
    def _start_gps(self) -> None:
        if self.config.gps is None or self._gps_started:
            return
        self._gps_started = True
        self._schedule_epoch()

    def _schedule_epoch(self) -> None:
        try:
            ep = self.config.gps.epoch(self._gps_index)
        except (IndexError, StopIteration, ValueError):
            return
        if ep is None:
            return
        self._gps_index += 1
        self.sched.call_at(round(ep.t_s * NS_PER_S), self._gps_epoch, ep)

    def _gps_epoch(self, ep: Any) -> None:
        t = self.sched.now_ns
        self.gps_epochs += 1
        if getattr(ep, "pps", True):     # a time pulse marks this epoch (whole UTC second)
            self.pps.rising_edge(t)
        if ep.data:
            self.uart2.send_from_host(ep.data, start_ns=t + round(ep.output_delay_s * NS_PER_S),
                                      baud=float(self.config.gps.baudrate))
        self._schedule_epoch()

    # -------------------------------------------------------------- counters
    def counters(self) -> dict[str, int]:
        """Everything counted on the board, flat: ``spi2.empty``, ``uart1.rx_overruns``, ..."""
        out: dict[str, int] = {}
        for bus in (self.spi1_bus, self.spi2_bus):
            for k, v in bus.counters.items():
                out[f"{bus.name}.{k}"] = v
        for u in (self.uart1, self.uart2, self.uart_gps_out):
            for k, v in u.counters.items():
                out[f"{u.name}.{k}"] = v
        for name, ch in self.adc.items():
            out[f"adc.{name}.conversions"] = ch.conversions
            out[f"adc.{name}.clips"] = ch.clips
        for i, tm in self.timers.items():
            out[f"timer{i}.fired"] = tm.fired
            out[f"timer{i}.missed"] = tm.missed
        for name, part in self.parts.items():
            for k, v in getattr(part, "faults", {}).items():
                out[f"part.{name}.{k}"] = v
        for k, v in self.servo.counters.items():
            out[f"servo.{k}"] = v
        for oc in self.oc:
            out[f"oc{oc.index}.writes"] = oc.writes
        out["pps.captures"] = self.pps.captures
        out["gps.epochs"] = self.gps_epochs
        out["cpu.callbacks"] = self.cpu.callbacks_run
        out["cpu.max_pending"] = self.cpu.max_pending
        out["resets.power_on"] = self.resets["power_on"]
        out["resets.software"] = self.resets["software"]
        out["trace.transactions"] = (self.recorder.total_transactions if self.recorder.keep
                                     else self.spi1_bus.counters["transactions"]
                                     + self.spi2_bus.counters["transactions"])
        return out

    def write_vcd(self, path: str) -> int:
        return self.recorder.write_vcd(path, end_ns=self.sched.now_ns)


def _power_cycle_part(part: object, t_ns: int) -> None:
    fn = getattr(part, "power_cycle", None)
    if fn is None:
        return
    try:
        n = len(inspect.signature(fn).parameters)
    except (TypeError, ValueError):
        n = 0
    fn(t_ns) if n else fn()


def _updater_for(spec: SlotSpec, part: object) -> Callable[[object, SensedInputs, float], None]:
    """How the board refreshes this part's physical inputs from the sensor outputs."""
    axis = {"x": 0, "y": 1, "z": 2}.get(spec.name[-1:], 0)
    if hasattr(part, "rate_dps"):
        def gyro(p, inp, t_s, _a=axis):
            p.rate_dps = inp.rate_b_dps[_a]
            p.temp_c = inp.gyro_temp_c[_a]
        return gyro
    if hasattr(part, "accel_b_mps2"):
        def accel(p, inp, t_s):
            p.accel_b_mps2 = inp.accel_b_mps2
            p.temp_c = inp.accel_temp_c
        return accel
    if hasattr(part, "pressure_pa"):
        def pressure(p, inp, t_s):
            p.pressure_pa = inp.pressure_pa
            p.temp_c = inp.pressure_temp_c
        return pressure
    return lambda p, inp, t_s: None
