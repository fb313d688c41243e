"""The Feetech STS protocol: our packets are the SDK's byte for byte, the SDK gets right answers
from our emulator, and our board drives the emulator and names every fault."""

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
from assistive_arm_gym.hardware.bus_emulator import FeetechEmulator
from assistive_arm_gym.hardware.feetech import (
    STS,
    STS3215_MODEL,
    FeetechBoard,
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

scs = pytest.importorskip("scservo_sdk")


@pytest.fixture
def ph():
    return scs.PacketHandler(0)  # 0: little-endian words, the STS series


def _word(v: int) -> list[int]:
    return [scs.SCS_LOBYTE(v), scs.SCS_HIBYTE(v)]


# --- packets, byte for byte ------------------------------------------------------------------------
def test_instruction_packets_are_the_sdks(ph):
    port = RecordingSdkPort()
    ph.ping(port, 1)  # no answer: the ping alone is sent
    ph.readTx(port, 3, STS.PRESENT_POSITION, 2)
    port.is_using = False  # the SDK leaves the port taken until readRx
    ph.write1ByteTxOnly(port, 2, STS.TORQUE_ENABLE, 1)
    ph.write2ByteTxOnly(port, 7, STS.GOAL_POSITION, 3000)
    assert port.sent == [
        ping_packet(1),
        read_packet(3, 56, 2),
        write_packet(2, 40, b"\x01"),
        write_packet(7, 42, (3000).to_bytes(2, "little")),
    ]
    assert ping_packet(1) == bytes.fromhex("ff ff 01 02 01 fb")


def test_the_boards_sync_write_and_sync_read_are_the_sdks(ph):
    sdk_port = RecordingSdkPort()
    full = scs.GroupSyncWrite(sdk_port, ph, STS.ACCELERATION, 7)  # acc, goal, time, speed: SyncWritePosEx
    for i, goal in ((1, 100), (2, 2000), (3, 4095)):
        assert full.addParam(i, [50, *_word(goal), 0, 0, *_word(1000)])
    full.txPacket()
    goals_only = scs.GroupSyncWrite(sdk_port, ph, STS.GOAL_POSITION, 2)
    for i, goal in ((1, 10), (3, 20)):
        goals_only.addParam(i, _word(goal))
    goals_only.txPacket()
    read = scs.GroupSyncRead(sdk_port, ph, STS.PRESENT_POSITION, 2)
    for i in (1, 2, 3):
        read.addParam(i)
    read.txPacket()

    port = RecordingPort()
    board = FeetechBoard(port, [1, 2, 3], retries=0)
    board.write_goals({1: 100, 2: 2000, 3: 4095}, speed=1000, acceleration=5000)  # 5000 counts/s² = 50 units
    board.write_goals({1: 10, 3: 20})
    with pytest.raises(BoardTimeout, match="no status packet from servo 1"):
        board.read_positions()
    assert bytes(port.sent) == b"".join(sdk_port.sent)
    assert sdk_port.sent[2] == sync_read_packet(56, 2, [1, 2, 3])


def test_the_sdk_reads_our_status_packets(ph):
    port = RecordingSdkPort(encode_packet(1, 0x20, b"\x00\x08"))
    data, result, error = ph.readRx(port, 1, 2)
    assert (result, data, error) == (scs.COMM_SUCCESS, [0x00, 0x08], 0x20)
    assert "Overload" in ph.getRxPacketError(error)
    bad = bytearray(encode_packet(1, 0, b"\x00\x08"))
    bad[-1] ^= 1
    _, result, _ = ph.readRx(RecordingSdkPort(bytes(bad)), 1, 2)
    assert result == scs.COMM_RX_CORRUPT


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 0xFD), st.integers(0, 255), st.binary(max_size=20))
def test_any_write_is_the_sdks_and_decodes_back(servo_id, address, data):
    ph = scs.PacketHandler(0)
    port = RecordingSdkPort()
    ph.writeTxOnly(port, servo_id, address, len(data), list(data))
    packet = write_packet(servo_id, address, data)
    assert port.sent == [packet]
    p = decode_packet(packet)
    assert (p.servo_id, p.code, p.params) == (servo_id, 3, bytes((address,)) + data)
    found, used = split_packets(b"\x00\x13" + packet + packet[:3])  # noise before, a packet begun after
    assert [(q.servo_id, q.params) for q in found] == [(servo_id, p.params)] and used == 2 + len(packet)


# --- the SDK against the emulator --------------------------------------------------------------------
def test_the_sdk_gets_right_answers_from_the_emulator(ph, monkeypatch):
    monkeypatch.setattr(scs.port_handler, "LATENCY_TIMER", 250)  # ms: room for a loaded machine
    with FeetechEmulator(ids=(1, 2, 3), error=(3,)) as emu:
        port = scs.PortHandler(emu.port)
        assert port.openPort()
        try:
            assert ph.ping(port, 1) == (STS3215_MODEL, scs.COMM_SUCCESS, 0)
            assert ph.ping(port, 9)[1] == scs.COMM_RX_TIMEOUT
            _, result, error = ph.ping(port, 3)
            assert result == scs.COMM_SUCCESS and error & 0x20 and "Overload" in ph.getRxPacketError(error)
            for i in (1, 2):
                assert ph.write1ByteTxRx(port, i, STS.TORQUE_ENABLE, 1) == (scs.COMM_SUCCESS, 0)
            assert ph.read2ByteTxRx(port, 2, STS.PRESENT_POSITION) == (2048, scs.COMM_SUCCESS, 0)
            assert ph.write2ByteTxRx(port, 1, STS.GOAL_SPEED, 2000) == (scs.COMM_SUCCESS, 0)
            write = scs.GroupSyncWrite(port, ph, STS.GOAL_POSITION, 2)
            write.addParam(1, _word(2548))
            write.addParam(2, _word(2048))
            assert write.txPacket() == scs.COMM_SUCCESS
            read = scs.GroupSyncRead(port, ph, STS.PRESENT_POSITION, 2)
            read.addParam(1)
            read.addParam(2)
            seen = []
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline and (not seen or seen[-1] != 2548):
                assert read.txRxPacket() == scs.COMM_SUCCESS
                seen.append(read.getData(1, STS.PRESENT_POSITION, 2))
                assert read.getData(2, STS.PRESENT_POSITION, 2) == 2048
            assert seen[-1] == 2548 and seen == sorted(seen), "it moves toward its goal and arrives"
            assert ph.read1ByteTxRx(port, 1, STS.PRESENT_VOLTAGE) == (74, scs.COMM_SUCCESS, 0)
        finally:
            port.closePort()
    with FeetechEmulator(ids=(1, 2), duplicate=(2,)) as emu:
        port = scs.PortHandler(emu.port)
        assert port.openPort()
        try:
            assert ph.ping(port, 1)[1] == scs.COMM_SUCCESS
            assert ph.ping(port, 2)[1] == scs.COMM_RX_CORRUPT, "two servos with one id collide"
        finally:
            port.closePort()


# --- our board against the emulator ------------------------------------------------------------------
def test_the_board_moves_the_servos_and_reads_where_they_are():
    with board_on(FeetechEmulator(ids=(1, 2, 3)), FeetechBoard) as (emu, board):
        assert board.models == {1: STS3215_MODEL, 2: STS3215_MODEL, 3: STS3215_MODEL}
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
        assert (state.position, state.moving, state.voltage, state.temperature) == (1748, False, 7.4, 32.0)
        board.check()
        assert board.read_errors() == {1: 0, 2: 0, 3: 0}
        board.move({1: 2048}, 0.3)  # the Board interface: arrive in 0.3 s
        time.sleep(0.6)
        assert board.query_positions([1]) == {1: 2048.0}
        _, events = emu.snapshot()
        assert [e.detail["counts"] for e in events if e.kind == "goal" and e.detail["id"] == 1] == [2548, 2048]


def test_stop_holds_where_the_servos_are_even_with_one_silent():
    with board_on(FeetechEmulator(ids=(1, 2, 3)), FeetechBoard, timeout=FAULT_TIMEOUT) as (emu, board):
        board.move({1: 2048, 2: 2048, 3: 2048}, 0.0)
        board.write_goals({1: 3048, 2: 1048}, speed=400, acceleration=0)
        time.sleep(0.3)
        emu.inject("silent", 3)
        board.stop()
        held = board.read_positions([1, 2])
        assert 2048 < held[1] < 3048 and 1048 < held[2] < 2048, "stopped part way"
        time.sleep(0.2)
        assert board.read_positions([1, 2]) == held


def test_bad_goals_and_ids_send_nothing():
    with pytest.raises(ValueError, match="servo id 2 is configured twice"):
        FeetechBoard(RecordingPort(), [1, 2, 2])
    board = FeetechBoard(port := RecordingPort(), [1, 2, 3])
    with pytest.raises(UnsafeCommand, match=r"outside the allowed 0\.\.4095"):
        board.write_goals({1: 2048, 2: 4096})
    with pytest.raises(UnsafeCommand, match="servo 9 is not one of this arm's"):
        board.write_goals({9: 2048})
    with pytest.raises(ValueError, match="no speed given for servo 2; nothing sent"):
        board.write_goals({1: 2048, 2: 2048}, speed={1: 100.0}, acceleration=0)
    board.limits[3] = (1000.0, 3000.0)
    with pytest.raises(UnsafeCommand, match="channel 3"):
        board.write_goals({3: 3001})
    assert port.sent == b""


def test_a_stalled_servo_stops_where_it_is_and_reports_full_load():
    with board_on(FeetechEmulator(ids=(1, 2), stall=(2,), stall_after=0.1), FeetechBoard, ids=(1, 2)) as (_, board):
        board.torque(True)
        board.write_goals({1: 2548, 2: 2548}, speed=1000, acceleration=0)
        time.sleep(0.8)
        where = board.read_positions()
        assert where[1] == 2548 and 2048 < where[2] < 2400, "stopped after moving ~0.1 s"
        state = board.read_state()
        assert state[2].load == 1.0 and not state[2].moving and board.read_positions()[2] == where[2]


def test_an_error_bit_is_raised_naming_the_servo_and_the_bit():
    with board_on(FeetechEmulator(ids=(1, 2, 3), error=(2,)), FeetechBoard, open_board=False) as (emu, board):
        with pytest.raises(BoardReportedError, match=r"feetech: servo 2 reports overload \(status error bits 0x20\)"):
            board.open()
    with board_on(FeetechEmulator(ids=(1, 2, 3)), FeetechBoard) as (emu, board):
        emu.inject("error", 3)
        assert board.read_errors() == {1: 0, 2: 0, 3: 0x20}
        with pytest.raises(BoardReportedError, match="servo 3 reports overload"):
            board.read_positions()
        with pytest.raises(BoardReportedError, match="servo 3 reports overload"):
            board.check()


def test_a_silent_servo_is_named_after_bounded_retries():
    emulator = FeetechEmulator(ids=(1, 2, 3), silent=(3,))
    with board_on(emulator, FeetechBoard, timeout=FAULT_TIMEOUT, open_board=False) as (emu, board):
        with pytest.raises(BoardTimeout, match=r"no status packet from servo 3 .*\(3 tries\).*is servo 3 powered"):
            board.open()
        assert sum(e.kind == "ping" for e in emu.snapshot()[1]) == 1 + 1 + 3, "servo 3 asked three times"
    with board_on(FeetechEmulator(ids=(1, 2, 3)), FeetechBoard, timeout=FAULT_TIMEOUT, retries=1) as (emu, board):
        emu.inject("silent", 2)
        message = r"no status packet from servo 2 in answer to SYNC READ.*servo 3, next in line.*\(2 tries\)"
        with pytest.raises(BoardTimeout, match=message):
            board.read_positions()


def test_a_bad_checksum_is_garbage_and_one_is_retried():
    # open: PING and READ of the model number per servo, six replies
    with board_on(FeetechEmulator(ids=(1, 2, 3), corrupt=6), FeetechBoard, timeout=FAULT_TIMEOUT) as (emu, board):
        with pytest.raises(BoardGarbage, match=r"garbled status packet from servo 1 .*bad checksum.*\(3 tries\)"):
            board.read_positions()
    with board_on(FeetechEmulator(ids=(1, 2, 3), corrupt=6, corrupt_count=1), FeetechBoard, timeout=FAULT_TIMEOUT) as (emu, b):
        assert b.read_positions() == {1: 2048, 2: 2048, 3: 2048}
        assert [e.kind for e in emu.snapshot()[1]].count("reply_corrupted") == 1


def test_a_duplicate_id_is_named():
    with board_on(FeetechEmulator(ids=(1, 2), duplicate=(2,)), FeetechBoard, ids=(1, 2), open_board=False) as (_, board):
        with pytest.raises(BoardGarbage, match=r"servo 2 .* two servos with id 2 on the bus"):
            board.open()


def test_the_emulator_command_serves_feetech_servos_with_faults():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [sys.executable, "-m", "assistive_arm_gym.commands", "emulator", "--board", "feetech", "--ids", "1", "2"]
    proc = subprocess.Popen([*argv, "--error", "2"], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/"), path
        with serial.serial_for_url(path, baudrate=1_000_000, timeout=2.0) as port:
            board = FeetechBoard(port, [1, 2])
            with pytest.raises(BoardReportedError, match="servo 2 reports overload"):
                board.open()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 0 and " ping id=1" in out and " ping id=2" in out
