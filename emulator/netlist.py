"""The board netlist as data: which part sits on which chip-select, in which supply domain, and
which level-shifting buffers lie between it and the MCU.

One line per slave (``#`` starts a comment)::

    bus   slot  name      part        supply_v  to_part  from_part
    spi2  Y0    gyro_x    adis16100   5.0       hct      lcx

* ``slot``: ``Y0``..``Y7`` = 74HC138 output on SPI2; ``CS`` = the bus's own chip-select pin.
* ``to_part``: buffer on SCK/MOSI/CS towards the part (``hct``, ``lcx`` or ``-`` for a wire).
* ``from_part``: buffer on the part's MISO towards the MCU (``lcx``, ``hct`` or ``-``).

A variant is one line: ``DEFAULT.with_line("spi2 Y0 gyro_x adis16100 5.0 - lcx")`` takes the HCT
out of gyro_x's inputs. Board default (docs/ARCHITECTURE.md): gyros on Y0..Y2 at 5 V behind
HCT (in) and LCX (out), accelerometer Y3 and pressure Y4 at 3.3 V, Y5..Y7 empty, the flash alone
on SPI1.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

BUFFERS = ("hct", "lcx")
SLOTS = tuple(f"Y{i}" for i in range(8)) + ("CS",)


class NetlistError(ValueError):
    """A netlist line that cannot be understood."""


@dataclass(frozen=True, slots=True)
class SlotSpec:
    bus: str            # "spi1" | "spi2"
    slot: str           # "Y0".."Y7" | "CS"
    name: str           # board name of the slave ("gyro_x", ...)
    part: str           # part kind ("adis16100", ...), or "none" for an empty slot
    supply_v: float
    to_part: str | None
    from_part: str | None

    @property
    def index(self) -> int | None:
        """Decoder output number, or None for a direct chip-select."""
        return int(self.slot[1]) if self.slot.startswith("Y") else None

    def line(self) -> str:
        return (f"{self.bus} {self.slot} {self.name} {self.part} {self.supply_v:g} "
                f"{self.to_part or '-'} {self.from_part or '-'}")


def parse_line(line: str) -> SlotSpec | None:
    text = line.split("#", 1)[0].strip()
    if not text:
        return None
    f = text.split()
    if len(f) != 7:
        raise NetlistError(f"netlist line needs 7 fields (bus slot name part supply_v "
                           f"to_part from_part): {line.strip()!r}")
    bus, slot, name, part, supply, to_p, from_p = f
    if bus not in ("spi1", "spi2"):
        raise NetlistError(f"unknown bus {bus!r} in {line.strip()!r}")
    if slot not in SLOTS:
        raise NetlistError(f"unknown slot {slot!r} (Y0..Y7 or CS) in {line.strip()!r}")
    try:
        supply_v = float(supply)
    except ValueError:
        raise NetlistError(f"supply_v must be a number, got {supply!r}") from None
    if supply_v not in (3.3, 5.0):
        raise NetlistError(f"supply_v must be 3.3 or 5.0, got {supply!r}")
    bufs = []
    for b in (to_p, from_p):
        if b != "-" and b not in BUFFERS:
            raise NetlistError(f"unknown buffer {b!r} (hct, lcx or -) in {line.strip()!r}")
        bufs.append(None if b == "-" else b)
    return SlotSpec(bus, slot, name, part, supply_v, bufs[0], bufs[1])


@dataclass(frozen=True, slots=True)
class Netlist:
    slots: tuple[SlotSpec, ...]

    @classmethod
    def parse(cls, text: str) -> Netlist:
        specs = [s for s in (parse_line(ln) for ln in text.splitlines()) if s is not None]
        seen: set[tuple[str, str]] = set()
        names: set[str] = set()
        for s in specs:
            if (s.bus, s.slot) in seen:
                raise NetlistError(f"{s.bus} {s.slot} is used twice")
            if s.name in names:
                raise NetlistError(f"slave name {s.name!r} is used twice")
            if s.bus == "spi2" and s.slot == "CS":
                raise NetlistError("spi2 slaves sit on decoder outputs Y0..Y7")
            seen.add((s.bus, s.slot))
            names.add(s.name)
        return cls(tuple(specs))

    def with_line(self, line: str) -> Netlist:
        """Replace (same bus and slot) or add one slave."""
        new = parse_line(line)
        if new is None:
            return self
        kept = [s for s in self.slots if (s.bus, s.slot) != (new.bus, new.slot)]
        return Netlist.parse("\n".join([s.line() for s in kept] + [new.line()]))

    def without(self, name: str) -> Netlist:
        return Netlist(tuple(s for s in self.slots if s.name != name))

    def on_bus(self, bus: str) -> list[SlotSpec]:
        return [s for s in self.slots if s.bus == bus and s.part != "none"]

    def by_name(self, name: str) -> SlotSpec:
        for s in self.slots:
            if s.name == name:
                return s
        raise KeyError(name)

    def text(self) -> str:
        return "\n".join(s.line() for s in self.slots) + "\n"


DEFAULT_TEXT = """\
# bus  slot name      part        supply_v to_part from_part
spi2   Y0   gyro_x    adis16100   5.0      hct     lcx
spi2   Y1   gyro_y    adis16100   5.0      hct     lcx
spi2   Y2   gyro_z    adis16100   5.0      hct     lcx
spi2   Y3   accel     lis3lv02dq  3.3      -       -
spi2   Y4   pressure  scp1000     3.3      -       -
spi1   CS   flash     m25p64      3.3      -       -
"""

DEFAULT = Netlist.parse(DEFAULT_TEXT)

#: named variants, each one line away from the default
VARIANTS: dict[str, Netlist] = {
    "default": DEFAULT,
    "no_hct": DEFAULT.with_line("spi2 Y0 gyro_x adis16100 5.0 - lcx"),
    "no_lcx": DEFAULT.with_line("spi2 Y0 gyro_x adis16100 5.0 hct -"),
}


def load(spec: str | Netlist | None) -> Netlist:
    """A variant name, a netlist file path, netlist text, a Netlist, or None (default)."""
    if spec is None:
        return DEFAULT
    if isinstance(spec, Netlist):
        return spec
    if spec in VARIANTS:
        return VARIANTS[spec]
    if "\n" in spec:
        return Netlist.parse(spec)
    p = Path(spec)
    if p.is_file():
        from emulator.named_files import read_text

        return Netlist.parse(read_text(p, NetlistError, "netlist text file"))
    raise NetlistError(f"unknown netlist {spec!r}: use one of {', '.join(VARIANTS)} or a file")
