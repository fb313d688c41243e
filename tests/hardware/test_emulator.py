"""The board emulators answer like the boards do."""

from __future__ import annotations

import time

import pytest
import serial

from assistive_arm_gym.hardware.emulator import MaestroEmulator, SSC32Emulator
from assistive_arm_gym.hardware.pwm import Maestro


def test_emulators_answer_like_the_boards():
    """Direct byte exchanges with both emulators through pyserial."""
    with SSC32Emulator() as emu, serial.serial_for_url(emu.port, baudrate=115200, timeout=0.5) as port:
        port.write(b"VER\r")
        assert port.read_until(b"\r") == b"SSC32-V2.50USB\r"
        port.write(b"QP 3\r")
        assert port.read(1) == b"\x00"  # never commanded
        port.write(b"#3P1500\r#3 P2000 T2000\r")  # 2 s: far longer than the queries below take
        port.write(b"Q\r")
        assert port.read(1) == b"+"
        port.write(b"QP3\r")
        assert 150 <= port.read(1)[0] < 200
        time.sleep(0.3)  # some way into the move
        port.write(b"#3P17\x1bSTOP 3\r")  # ESC drops the half command
        time.sleep(0.25)
        port.write(b"Q\rQP3\r")
        state, pos = port.read(2)
        assert state == ord(".") and 152 <= pos < 199, "stopped part way"
    with MaestroEmulator() as emu, serial.serial_for_url(emu.port, baudrate=115200, timeout=0.5) as port:
        port.write(bytes((0x84, 2, 0x70, 0x2E)))  # 6000 quarter-µs = 1500 µs
        port.write(bytes((0x90, 2)))
        assert port.read(2) == bytes((0x70, 0x17))
        port.write(bytes((0x87, 2, 10, 0, 0x84, 2, 0x40, 0x3E, 0x93)))  # slow move to 2000 µs
        assert port.read(1) == b"\x01"
        port.write(b"\x05" + bytes((0xA1,)))  # a data byte without a command: protocol error
        assert port.read(2) == bytes((0x10, 0x00))
        port.write(bytes((0xA1,)))
        assert port.read(2) == b"\x00\x00", "reading the errors clears them"
        assert Maestro.quantize(1500.1) == 1500.0 and Maestro.quantize(1500.13) == 1500.25


def test_emulator_command_rejects_bad_counts(capsys, monkeypatch):
    from assistive_arm_gym.commands.emulator import main

    monkeypatch.setenv("COLUMNS", "200")
    with pytest.raises(SystemExit) as exc:  # tyro reports the config's ValueError, exit 2
        main(["--drop-replies", "-1"])
    assert exc.value.code == 2
    assert "--drop-replies N must be >= 0" in capsys.readouterr().err
