"""The emulated devices follow the datasheets (read straight through the bus interface)."""

import errno
import math

import pytest

from onearm.hardware.fakes import (
    EmulatedClock,
    FakeMPU6050Bus,
    FakePCA9685Bus,
    FakePWMTree,
    G,
    StreamSource,
    at_rest,
)

A = 0x68


def test_power_on_state_asleep_and_frozen():
    bus = FakeMPU6050Bus(at_rest())
    assert bus.read_byte_data(A, 0x6B) == 0x40
    assert bus.read_byte_data(A, 0x75) == 0x68
    bus.advance_to(1.0)
    assert bus.read_i2c_block_data(A, 0x3B, 14) == [0] * 14  # asleep: no samples
    bus.write_byte_data(A, 0x6A, 0x40)
    bus.write_byte_data(A, 0x23, 0x78)
    bus.advance_to(2.0)
    assert bus.read_byte_data(A, 0x72) == 0 and bus.read_byte_data(A, 0x73) == 0


def test_wake_then_sample_then_sleep_freezes():
    src = StreamSource()
    bus = FakeMPU6050Bus(src)
    bus.write_byte_data(A, 0x6B, 0x01)
    src.push(0.0, [0, 0, G], [0, 0, 0])
    bus.advance_to(0.01)
    z = bus.read_i2c_block_data(A, 0x3F, 2)
    assert (z[0] << 8 | z[1]) == 16384
    bus.write_byte_data(A, 0x6B, 0x41)
    src.push(0.02, [0, 0, -G], [0, 0, 0])
    bus.advance_to(0.05)
    assert bus.read_i2c_block_data(A, 0x3F, 2) == z


def test_reset_bit_self_clears_and_restores_defaults():
    bus = FakeMPU6050Bus()
    bus.write_byte_data(A, 0x6B, 0x01)
    bus.write_byte_data(A, 0x1C, 0x18)
    bus.write_byte_data(A, 0x6B, 0x80)
    reads = [bus.read_byte_data(A, 0x6B) for _ in range(4)]
    assert reads[0] & 0x80 and reads[-1] == 0x40
    assert bus.read_byte_data(A, 0x1C) == 0


def test_range_bits_change_the_encoding_and_saturate():
    bus = FakeMPU6050Bus(at_rest((0, 0, 3 * G)))
    bus.write_byte_data(A, 0x6B, 0x01)
    for bits, want in ((0, 32767), (1, 3 * 8192), (2, 3 * 4096), (3, 3 * 2048)):
        bus.write_byte_data(A, 0x1C, bits << 3)
        bus.advance_to(bus.t + 0.01)
        hi, lo = bus.read_i2c_block_data(A, 0x3F, 2)
        assert (hi << 8 | lo) == want


@pytest.mark.parametrize("dlpf, div, rate", [(3, 0, 1000), (3, 4, 200), (0, 7, 1000),
                                             (7, 0, 8000), (1, 99, 10)])
def test_fifo_fills_at_the_sample_rate(dlpf, div, rate):
    bus = FakeMPU6050Bus()
    for reg, v in ((0x6B, 1), (0x1A, dlpf), (0x19, div), (0x6A, 0x44), (0x23, 0x78)):
        bus.write_byte_data(A, reg, v)
    assert bus.read_byte_data(A, 0x6A) == 0x40  # FIFO_RESET self-clears
    t0 = bus.t
    bus.advance_to(t0 + 0.04 - 1e-9)
    n = bus.read_byte_data(A, 0x72) << 8 | bus.read_byte_data(A, 0x73)
    assert n == min(1024, 12 * math.ceil(0.04 * rate - 1e-6))  # first sample at t0


def test_fifo_overflow_at_1024_bytes_and_flag_clears_on_read():
    bus = FakeMPU6050Bus()
    for reg, v in ((0x6B, 1), (0x1A, 3), (0x6A, 0x40), (0x23, 0x78)):
        bus.write_byte_data(A, reg, v)
    bus.advance_to(0.2)
    assert len(bus.fifo) == 1024
    assert bus.read_byte_data(A, 0x3A) & 0x10
    assert not bus.read_byte_data(A, 0x3A) & 0x10
    bus.write_byte_data(A, 0x6A, 0x44)
    assert len(bus.fifo) == 0


def test_faults():
    bus = FakeMPU6050Bus()
    bus.fail_next(2)
    for _ in range(2):
        with pytest.raises(OSError) as e:
            bus.read_byte_data(A, 0x75)
        assert e.value.errno == errno.EREMOTEIO
    assert bus.read_byte_data(A, 0x75) == 0x68
    with pytest.raises(OSError):
        bus.read_byte_data(0x69, 0x75)  # nobody there: no ACK
    bus.stop_after(1)
    bus.read_byte_data(A, 0x75)
    with pytest.raises(OSError):
        bus.read_byte_data(A, 0x75)
    bus2 = FakeMPU6050Bus(who_am_i=0x70)
    assert bus2.read_byte_data(A, 0x75) == 0x70
    bus2.stuck = True
    with pytest.raises(TimeoutError):
        bus2.read_byte_data(A, 0x75)


def test_pwm_tree_export_unexport_and_decode(tmp_path):
    tree = FakePWMTree(tmp_path, attr_delay=1)
    (tree.chip_dir / "export").write_text("1\n")
    tree.service()
    assert (tree.chip_dir / "pwm1").is_dir() and not tree.exported(1)
    tree.service()
    assert tree.exported(1) and tree.pulse_us(1) == 0.0
    d = tree.chip_dir / "pwm1"
    (d / "period").write_text("20000000\n")
    (d / "duty_cycle").write_text("1234000\n")
    assert tree.pulse_us(1) == 0.0  # not enabled
    (d / "enable").write_text("1\n")
    assert tree.pulse_us(1) == 1234.0
    (d / "duty_cycle").write_text("30000000\n")
    with pytest.raises(ValueError, match="EINVAL"):
        tree.pulse_us(1)
    (tree.chip_dir / "unexport").write_text("1\n")
    tree.service()
    assert not d.exists() and tree.state(1) is None


def test_emulated_clock_calls_listeners_in_order():
    clock, seen = EmulatedClock(), []
    clock.listeners += [lambda t: seen.append(("a", t)), lambda t: seen.append(("b", t))]
    clock.sleep(0.5)
    assert seen == [("a", 0.5), ("b", 0.5)] and clock.now() == 0.5


def test_fake_pca9685_ignores_prescale_while_awake():
    bus = FakePCA9685Bus()
    bus.write_byte_data(0x40, 0x00, 0x01)  # wake
    bus.write_byte_data(0x40, 0xFE, 121)
    assert bus.regs[0xFE] == 0x1E
    assert bus.pulse_us(0) == 0.0  # full-off at power-on
