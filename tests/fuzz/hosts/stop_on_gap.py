"""Planted bug: on a sequence gap it waits for the "missing" frames forever and stops reading."""

import time

from _common import events, port_arg

from protocol_spec.codec import SequenceGap

for ev in events(port_arg()):
    if isinstance(ev, SequenceGap):
        while True:            # waits for a retransmission that never comes
            time.sleep(1.0)
