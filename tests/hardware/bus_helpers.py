"""Shared pieces of the bus-servo tests: a stand-in for the vendor SDKs' PortHandler that records
what their packet handlers write, and a board on an emulator's pseudo-terminal."""

from __future__ import annotations

import contextlib

import serial

# A reply timeout far above what the emulator needs: a thread not scheduled for a while on a loaded
# machine is not taken for a silent servo. The fault tests wait it out once per try.
TIMEOUT = 1.0
FAULT_TIMEOUT = 0.25


class RecordingSdkPort:
    """What the SDKs' packet handlers call on a PortHandler: written packets are kept in ``sent``;
    reads return ``replies`` (then nothing), and every wait has timed out already."""

    def __init__(self, replies: bytes = b""):
        self.sent: list[bytes] = []
        self.replies = bytearray(replies)
        self.is_using = False
        self.baudrate = 1_000_000

    def clearPort(self):
        pass

    def writePort(self, packet):
        self.sent.append(bytes(packet))
        return len(packet)

    def readPort(self, length):
        out, self.replies[:length] = bytes(self.replies[:length]), b""
        return out

    def setPacketTimeout(self, packet_length):
        pass

    def setPacketTimeoutMillis(self, msec):
        pass

    def isPacketTimeout(self):
        return True

    def getBaudRate(self):
        return self.baudrate


class RecordingPort:
    """A pyserial-like port that keeps every byte written and answers ``replies`` (then nothing)."""

    timeout = 0.0
    in_waiting = 0

    def __init__(self, replies: bytes = b""):
        self.sent = bytearray()
        self.replies = bytearray(replies)

    def write(self, data):
        self.sent += data
        return len(data)

    def read(self, n):
        out, self.replies[:n] = bytes(self.replies[:n]), b""
        return out

    def reset_input_buffer(self):
        pass

    def close(self):
        pass


@contextlib.contextmanager
def board_on(emulator, board_cls, ids=(1, 2, 3), timeout=TIMEOUT, retries=2, open_board=True):
    """``board_cls`` on ``emulator``'s pty (started here), opened unless ``open_board`` is false."""
    with emulator as emu, serial.serial_for_url(emu.port, baudrate=1_000_000, timeout=timeout) as port:
        board = board_cls(port, ids, retries=retries)
        if open_board:
            board.open()
        yield emu, board
