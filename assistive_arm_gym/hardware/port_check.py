"""What users of bus-servo arms trip over at the serial port, said plainly: a port they may not
open (which group to join) and a USB adapter whose latency timer is longer than a control period
allows (the FTDI chips of Dynamixel's U2D2 and many Feetech adapters default to 16 ms)."""

from __future__ import annotations

import errno
import grp
import os
from pathlib import Path

__all__ = ["port_hint", "usb_latency_ms", "latency_problem"]

SYSFS_SERIAL = Path("/sys/bus/usb-serial/devices")


def port_hint(exc: BaseException, port: str) -> str:
    """``exc`` (from opening ``port``) with what to do about it where that is known."""
    text = str(exc)
    code = getattr(exc, "errno", None)
    if code == errno.EACCES or "Permission denied" in text:
        try:
            group = grp.getgrgid(os.stat(port).st_gid).gr_name
        except (OSError, KeyError):
            group = "dialout"
        return (
            f"{text}: you may not open {port}; join its group ({group}): sudo usermod -aG {group} $USER, "
            "then log out and in again"
        )
    if code == errno.ENOENT or "No such file" in text:
        return f"{text}: no device at {port}; is the adapter plugged in (ls /dev/ttyUSB* /dev/ttyACM*)?"
    if code == errno.EBUSY or "busy" in text.lower():
        return f"{text}: another program holds {port} (a second deploy, the GUI, a serial monitor?)"
    return text


def usb_latency_ms(port: str, sysfs: Path = SYSFS_SERIAL) -> int | None:
    """The USB-serial adapter's latency timer (ms) for ``port`` (e.g. ``/dev/ttyUSB0``), or ``None``
    where the port has none (a pseudo-terminal, an ACM device, not Linux)."""
    name = Path(os.path.realpath(port)).name
    try:
        return int((sysfs / name / "latency_timer").read_text().strip())
    except (OSError, ValueError):
        return None


def latency_problem(port: str, period_s: float, sysfs: Path = SYSFS_SERIAL) -> str | None:
    """A problem if the adapter's latency timer takes more than a quarter of a control period: every
    read waits for it, twice a period (the goals' write is not read back, the state's read is)."""
    ms = usb_latency_ms(port, sysfs)
    if ms is None or ms <= period_s * 1000 / 4:
        return None
    name = Path(os.path.realpath(port)).name
    return (
        f"{port}: the USB adapter's latency timer is {ms} ms, too long for a {period_s * 1000:.0f} ms control period; "
        f"set it to 1 ms: echo 1 | sudo tee {sysfs / name / 'latency_timer'}"
    )
