"""Protocol fuzzing: mutate the board's stream to a user's host program, or hostile commands to
the emulated firmware, and report what breaks (``insboard fuzz``; docs/fuzzing.md).

Pieces, one concern each: :mod:`.stream` (the clean recorded stream, its frames and the
continuous re-sequencing of cases), :mod:`.mutation` (a mutation as data and the case builder),
:mod:`.strategies` (byte, frame, structure, gps and timing mutators), :mod:`.channel` (delivering
bytes to a target over a pty or TCP and watching its backlog), :mod:`.oracle` (crash/hang
verdicts and signatures), :mod:`.minimise` (delta debugging), :mod:`.campaign` (the host fuzzing
loop), :mod:`.board` (command fuzzing of the firmware).
"""
