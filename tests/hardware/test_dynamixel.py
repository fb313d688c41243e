"""Dynamixel Protocol 2.0: our packets (CRC, byte stuffing) are the SDK's byte for byte, the SDK
gets right answers from our emulator, and our board drives the emulator and names every fault."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st

from assistive_arm_gym.hardware.board import BoardGarbage, BoardReportedError, BoardTimeout, UnsafeCommand
from assistive_arm_gym.hardware.bus_emulator import DynamixelEmulator
from assistive_arm_gym.hardware.dynamixel import (
    XM430_W350_MODEL,
    DynamixelBoard,
    XSeries,
    crc16,
    decode_packet,
    encode_packet,
    ping_packet,
    read_packet,
    split_packets,
    sync_read_packet,
    write_packet,
)
from tests.hardware.bus_helpers import FAULT_TIMEOUT, RecordingPort, RecordingSdkPort, board_on
from tests.hardware.helpers import ROOT

dxl = pytest.importorskip("dynamixel_sdk")


@pytest.fixture
def ph():
    return dxl.PacketHandler(2.0)


def _dword(v: int) -> list[int]:
    return [
        dxl.DXL_LOBYTE(dxl.DXL_LOWORD(v)),
        dxl.DXL_HIBYTE(dxl.DXL_LOWORD(v)),
        dxl.DXL_LOBYTE(dxl.DXL_HIWORD(v)),
        dxl.DXL_HIBYTE(dxl.DXL_HIWORD(v)),
    ]


# --- packets, byte for byte ------------------------------------------------------------------------
def test_instruction_packets_are_the_sdks(ph):
    port = RecordingSdkPort()
    ph.ping(port, 1)  # no answer: the ping alone is sent
    ph.readTx(port, 3, XSeries.PRESENT_POSITION, 4)
    port.is_using = False  # the SDK leaves the port taken until readRx
    ph.write1ByteTxOnly(port, 2, XSeries.TORQUE_ENABLE, 1)
    ph.write4ByteTxOnly(port, 7, XSeries.GOAL_POSITION, 3000)
    assert port.sent == [
        ping_packet(1),
        read_packet(3, 132, 4),
        write_packet(2, 64, b"\x01"),
        write_packet(7, 116, (3000).to_bytes(4, "little")),
    ]
    assert ping_packet(1) == bytes.fromhex("ff ff fd 00 01 03 00 01 19 4e"), "the e-Manual's example"


def _sdk_stuffed(ph, txpacket: list[int]) -> bytes:
    """What the SDK's txPacket means to send: its addStuffing, then header and CRC. (Its Python
    txPacket drops addStuffing's result when the packet grows, so dynamixel_sdk 4.1 puts such a
    packet on the wire unstuffed, which a servo would misread; the C++ SDK keeps it.)"""
    packet = ph.addStuffing(list(txpacket))
    total = (packet[5] | packet[6] << 8) + 7
    packet[0:4] = [0xFF, 0xFF, 0xFD, 0x00]
    crc = ph.updateCRC(0, packet, total - 2)
    packet[total - 2 : total] = [crc & 0xFF, crc >> 8]
    return bytes(packet[:total])


def _sdk_packet(ph, call) -> bytes:
    """The packet the SDK builds in ``call(port)``, stuffed and finished by :func:`_sdk_stuffed`."""
    built: list[list[int]] = []
    ph.txPacket = lambda port, txpacket: built.append(list(txpacket)) or dxl.COMM_SUCCESS
    try:
        call(RecordingSdkPort())
    finally:
        del ph.txPacket
    return _sdk_stuffed(ph, built[0])


def test_byte_stuffing_is_the_sdks(ph):
    data = [0xFF, 0xFF, 0xFD, 0x07, 0xFF, 0xFF, 0xFD, 0xFD]
    ours = write_packet(1, 0x1234, bytes(data))
    assert ours == _sdk_packet(ph, lambda port: ph.writeTxOnly(port, 1, 0x1234, len(data), data))
    assert ours.count(b"\xff\xff\xfd\xfd") == 2 and ours[5] == len(ours) - 7, "stuffed, and counted in the length"
    assert decode_packet(ours).params == b"\x34\x12" + bytes(data)
    status = encode_packet(1, 0x55, b"\x00" + bytes(data))  # a status packet the SDK must unstuff
    got, result, error = ph.readRx(RecordingSdkPort(status), 1, len(data))
    assert (result, got, error) == (dxl.COMM_SUCCESS, data, 0)
    board = DynamixelBoard(RecordingPort(status), [1], retries=0)
    assert board.read_register(1, 0x1234, len(data)) == bytes(data)


def test_the_boards_sync_write_and_sync_read_are_the_sdks(ph):
    sdk_port = RecordingSdkPort()
    per_unit_v, per_unit_a = 0.229 * 4096 / 60, 214.577 * 4096 / 3600  # counts/s and counts/s² per unit
    full = dxl.GroupSyncWrite(sdk_port, ph, XSeries.PROFILE_ACCELERATION, 12)
    for i, goal in ((1, 100), (2, 2000), (3, 4095)):
        assert full.addParam(i, [*_dword(round(5000 / per_unit_a)), *_dword(round(1000 / per_unit_v)), *_dword(goal)])
    full.txPacket()
    goals_only = dxl.GroupSyncWrite(sdk_port, ph, XSeries.GOAL_POSITION, 4)
    for i, goal in ((1, 10), (3, 20)):
        goals_only.addParam(i, _dword(goal))
    goals_only.txPacket()
    read = dxl.GroupSyncRead(sdk_port, ph, XSeries.PRESENT_POSITION, 4)
    for i in (1, 2, 3):
        read.addParam(i)
    read.txPacket()

    port = RecordingPort()
    board = DynamixelBoard(port, [1, 2, 3], retries=0)
    board.write_goals({1: 100, 2: 2000, 3: 4095}, speed=1000, acceleration=5000)
    board.write_goals({1: 10, 3: 20})
    with pytest.raises(BoardTimeout, match="no status packet from servo 1"):
        board.read_positions()
    assert bytes(port.sent) == b"".join(sdk_port.sent)
    assert sdk_port.sent[2] == sync_read_packet(132, 4, [1, 2, 3])


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=40))
def test_the_crc_is_the_sdks(data):
    assert crc16(data) == dxl.PacketHandler(2.0).updateCRC(0, list(data), len(data))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 0xFD), st.integers(0, 0xFFFF), st.binary(max_size=24))
def test_any_write_is_the_sdks_and_decodes_back(servo_id, address, data):
    ph = dxl.PacketHandler(2.0)
    packet = write_packet(servo_id, address, data)
    assert packet == _sdk_packet(ph, lambda port: ph.writeTxOnly(port, servo_id, address, len(data), list(data)))
    p = decode_packet(packet)
    assert (p.servo_id, p.instruction, p.params) == (servo_id, 3, address.to_bytes(2, "little") + data)
    found, used = split_packets(b"\x00\xff" + packet + packet[:5])  # noise before, a packet begun after
    assert [(q.servo_id, q.params) for q in found] == [(servo_id, p.params)] and used == 2 + len(packet)


# --- the SDK against the emulator --------------------------------------------------------------------
def test_the_sdk_gets_right_answers_from_the_emulator(ph, monkeypatch):
    monkeypatch.setattr(dxl.port_handler, "LATENCY_TIMER", 250)  # ms: room for a loaded machine
    with DynamixelEmulator(ids=(1, 2, 3), error=(3,)) as emu:
        port = dxl.PortHandler(emu.port)
        assert port.openPort()
        try:
            assert ph.ping(port, 1) == (XM430_W350_MODEL, dxl.COMM_SUCCESS, 0)
            assert ph.ping(port, 9)[1] == dxl.COMM_RX_TIMEOUT
            _, result, error = ph.ping(port, 3)
            assert result == dxl.COMM_SUCCESS and error & dxl.ERRBIT_ALERT
            assert ph.read1ByteTxRx(port, 3, XSeries.HARDWARE_ERROR)[0] == 0x20, "overload"
            for i in (1, 2):
                assert ph.write1ByteTxRx(port, i, XSeries.TORQUE_ENABLE, 1) == (dxl.COMM_SUCCESS, 0)
            assert ph.read4ByteTxRx(port, 2, XSeries.PRESENT_POSITION) == (2048, dxl.COMM_SUCCESS, 0)
            assert ph.write4ByteTxRx(port, 1, XSeries.PROFILE_VELOCITY, 128) == (dxl.COMM_SUCCESS, 0)  # ~2000 counts/s
            write = dxl.GroupSyncWrite(port, ph, XSeries.GOAL_POSITION, 4)
            write.addParam(1, _dword(2548))
            write.addParam(2, _dword(2048))
            assert write.txPacket() == dxl.COMM_SUCCESS
            read = dxl.GroupSyncRead(port, ph, XSeries.PRESENT_POSITION, 4)
            read.addParam(1)
            read.addParam(2)
            seen = []
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline and (not seen or seen[-1] != 2548):
                assert read.txRxPacket() == dxl.COMM_SUCCESS
                seen.append(read.getData(1, XSeries.PRESENT_POSITION, 4))
                assert read.getData(2, XSeries.PRESENT_POSITION, 4) == 2048
            assert seen[-1] == 2548 and seen == sorted(seen), "it moves toward its goal and arrives"
            assert ph.read2ByteTxRx(port, 1, XSeries.PRESENT_VOLTAGE) == (120, dxl.COMM_SUCCESS, 0)
            found, result = ph.broadcastPing(port)
            assert result == dxl.COMM_SUCCESS and found == {i: [XM430_W350_MODEL, 45] for i in (1, 2, 3)}
        finally:
            port.closePort()
    with DynamixelEmulator(ids=(1, 2), duplicate=(2,)) as emu:
        port = dxl.PortHandler(emu.port)
        assert port.openPort()
        try:
            assert ph.ping(port, 1)[1] == dxl.COMM_SUCCESS
            assert ph.ping(port, 2)[1] != dxl.COMM_SUCCESS, "two servos with one id collide"
        finally:
            port.closePort()


# --- our board against the emulator ------------------------------------------------------------------
def test_the_board_moves_the_servos_and_reads_where_they_are():
    with board_on(DynamixelEmulator(ids=(1, 2, 3)), DynamixelBoard) as (emu, board):
        assert board.models == {1: XM430_W350_MODEL, 2: XM430_W350_MODEL, 3: XM430_W350_MODEL}
        assert board.read_positions() == {1: 2048, 2: 2048, 3: 2048}
        board.torque(True)
        board.write_goals({1: 2548, 2: 1748, 3: 2048}, speed=500, acceleration=5000)
        first = board.read_positions()
        assert 2048 <= first[1] < 2548 and 1748 < first[2] <= 2048 and board.is_moving()
        deadline = time.monotonic() + 5
        while board.is_moving() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert board.read_positions() == {1: 2548, 2: 1748, 3: 2048}
        state = board.read_state()[2]
        assert (state.position, state.moving, state.voltage, state.temperature) == (1748, False, 12.0, 32.0)
        board.check()
        assert board.read_errors() == {1: 0, 2: 0, 3: 0}
        board.move({1: 2048}, 0.3)
        time.sleep(0.6)
        assert board.query_positions([1]) == {1: 2048.0}
        board.torque(False)
        assert [e.detail["counts"] for e in emu.snapshot()[1] if e.kind == "goal" and e.detail["id"] == 1] == [2548, 2048]


def test_stop_holds_where_the_servos_are_even_with_one_silent():
    with board_on(DynamixelEmulator(ids=(1, 2, 3)), DynamixelBoard, timeout=FAULT_TIMEOUT) as (emu, board):
        board.move({1: 2048, 2: 2048, 3: 2048}, 0.0)
        board.write_goals({1: 3048, 2: 1048}, speed=400, acceleration=0)
        time.sleep(0.3)
        emu.inject("silent", 3)
        board.stop()
        held = board.read_positions([1, 2])
        assert 2048 < held[1] < 3048 and 1048 < held[2] < 2048, "stopped part way"
        time.sleep(0.2)
        assert board.read_positions([1, 2]) == held


def test_bad_goals_send_nothing():
    board = DynamixelBoard(port := RecordingPort(), [1, 2, 3])
    with pytest.raises(UnsafeCommand, match=r"outside the allowed 0\.\.4095"):
        board.write_goals({1: -1})
    with pytest.raises(UnsafeCommand, match="servo 4 is not one of this arm's"):
        board.move({4: 2048}, 0.1)
    assert port.sent == b""


def test_a_stalled_servo_stops_where_it_is_and_reports_full_load():
    with board_on(DynamixelEmulator(ids=(1, 2), stall=(2,), stall_after=0.1), DynamixelBoard, ids=(1, 2)) as (_, board):
        board.torque(True)
        board.write_goals({1: 2548, 2: 2548}, speed=1000, acceleration=0)
        time.sleep(0.8)
        where = board.read_positions()
        assert where[1] == 2548 and 2048 < where[2] < 2400, "stopped after moving ~0.1 s"
        state = board.read_state()
        assert state[2].load == 1.0 and not state[2].moving and board.read_positions()[2] == where[2]


def test_an_error_bit_is_raised_naming_the_servo_and_the_bit():
    with board_on(DynamixelEmulator(ids=(1, 2, 3), error=(2,)), DynamixelBoard, open_board=False) as (_, board):
        message = r"dynamixel: servo 2 reports a hardware error: overload \(Hardware Error Status 0x20\)"
        with pytest.raises(BoardReportedError, match=message):
            board.open()
    with board_on(DynamixelEmulator(ids=(1, 2, 3)), DynamixelBoard) as (emu, board):
        emu.inject("error", 3)
        assert board.read_errors() == {1: 0, 2: 0, 3: 0x20}
        with pytest.raises(BoardReportedError, match="servo 3 reports a hardware error: overload"):
            board.read_positions()
        with pytest.raises(BoardReportedError, match="servo 3 reports overload"):
            board.check()


def test_a_silent_servo_is_named_after_bounded_retries():
    emulator = DynamixelEmulator(ids=(1, 2, 3), silent=(3,))
    with board_on(emulator, DynamixelBoard, timeout=FAULT_TIMEOUT, open_board=False) as (emu, board):
        with pytest.raises(BoardTimeout, match=r"no status packet from servo 3 .*\(3 tries\).*is servo 3 powered"):
            board.open()
    with board_on(DynamixelEmulator(ids=(1, 2, 3)), DynamixelBoard, timeout=FAULT_TIMEOUT, retries=1) as (emu, board):
        emu.inject("silent", 3)
        with pytest.raises(BoardTimeout, match=r"no status packet from servo 3 in answer to SYNC READ.*\(2 tries\)"):
            board.read_positions()


def test_a_bad_crc_is_garbage_and_one_is_retried():
    with board_on(DynamixelEmulator(ids=(1, 2, 3), corrupt=3), DynamixelBoard, timeout=FAULT_TIMEOUT) as (_, board):
        with pytest.raises(BoardGarbage, match=r"garbled status packet from servo 1 .*bad CRC.*\(3 tries\)"):
            board.read_positions()
    with board_on(DynamixelEmulator(ids=(1, 2, 3), corrupt=4, corrupt_count=1), DynamixelBoard, timeout=FAULT_TIMEOUT) as (
        emu,
        board,
    ):
        assert board.read_positions() == {1: 2048, 2: 2048, 3: 2048}, "servo 2's bad reply was asked again"
        assert [e.kind for e in emu.snapshot()[1]].count("reply_corrupted") == 1


def test_a_duplicate_id_is_named():
    with board_on(DynamixelEmulator(ids=(1, 2), duplicate=(2,)), DynamixelBoard, ids=(1, 2), open_board=False) as (_, board):
        with pytest.raises(BoardGarbage, match=r"servo 2 .* two servos with id 2 on the bus"):
            board.open()


def test_the_emulator_command_serves_dynamixel_servos_with_faults():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [sys.executable, "-m", "assistive_arm_gym.commands", "emulator", "--board", "dynamixel", "--ids", "1", "2", "3"]
    proc = subprocess.Popen([*argv, "--duplicate", "3"], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/"), path
        with serial.serial_for_url(path, baudrate=57600, timeout=2.0) as port:
            board = DynamixelBoard(port, [1, 2, 3], retries=0)
            with pytest.raises(BoardGarbage, match="two servos with id 3"):
                board.open()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 0 and " ping id=1" in out and " collision id=3" in out
