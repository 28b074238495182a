"""Fault injection: the catalogue (``catalogue``), fault files (``loader``), where each kind acts
(``sensor_faults``, ``gps_faults``, ``line_faults``, ``board_faults``) and one run's schedule and
proof (``schedule``: the fault log ``<truth stem>_faults.jsonl``). See docs/faults.md."""

from emulator.faults.catalogue import KINDS, Fault, FaultFileError, check_fault, check_schedule
from emulator.faults.loader import load_faults
from emulator.faults.schedule import FaultSchedule, fault_log_path

__all__ = ["KINDS", "Fault", "FaultFileError", "FaultSchedule", "check_fault", "check_schedule",
           "fault_log_path", "load_faults"]
