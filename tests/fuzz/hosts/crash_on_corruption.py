"""Planted bug: treats any corrupted frame as impossible and dies on the first one."""

from _common import events, port_arg

from protocol_spec.codec import Corruption

for ev in events(port_arg()):
    if isinstance(ev, Corruption):
        raise RuntimeError(f"corrupt frame on the link: {ev.reason}")
