"""A user's output check for ``--check``: fails when the file holds a corrupt frame."""

import sys

from protocol_spec.codec import Corruption, decode_all

bad = [e for e in decode_all(open(sys.argv[1], "rb").read()) if isinstance(e, Corruption)]
if bad:
    sys.exit(f"output holds {len(bad)} corrupt frame(s), first: {bad[0].reason}")
