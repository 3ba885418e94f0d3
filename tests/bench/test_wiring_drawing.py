"""bench/wiring_drawing.py: its netlist follows the robot config and the code's pin maps,
the drawing is written, and docs/robot.md's wiring table says what the netlist does."""

import dataclasses
import importlib.util
import re
import sys
from pathlib import Path

import pytest

from onearm.errors import BadInput
from onearm.robots.pi.config import load_robot_config

ROOT = Path(__file__).resolve().parents[2]
SPEC = importlib.util.spec_from_file_location("wiring_drawing", ROOT / "bench" / "wiring_drawing.py")
wd = sys.modules["wiring_drawing"] = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(wd)


def _to_pi(wires) -> dict[tuple[str, str], int]:
    return {(w.part, w.terminal): w.to_terminal for w in wires if w.to_part == wd.PI}


def test_the_default_wiring_is_the_shipped_configs():
    pins = _to_pi(wd.netlist())
    assert pins[("shoulder servo", "signal")] == 12 and pins[("elbow servo", "signal")] == 35
    assert (pins[("MPU6050", "SDA")], pins[("MPU6050", "SCL")]) == (3, 5)
    assert wd.HEADER[pins[("MPU6050", "GND")] - 1] == "GND"
    assert wd.HEADER[pins[("MPU6050", "VCC")] - 1] == "3V3"
    assert wd.HEADER[pins[("regulator/BEC", "out -")] - 1] == "GND"  # the common ground
    jumper = next(w for w in wd.netlist() if (w.part, w.terminal) == ("MPU6050", "AD0"))
    assert (jumper.to_part, jumper.to_terminal) == ("MPU6050", "GND")  # 0x68


def test_the_servo_pins_follow_the_pwm_channel_map(monkeypatch):
    import onearm.hardware.pwm

    monkeypatch.setattr(onearm.hardware.pwm, "PWM_2CHAN_BCM", (12, 13))
    pins = _to_pi(wd.netlist())
    assert pins[("shoulder servo", "signal")] == 32 and pins[("elbow servo", "signal")] == 33


def test_the_netlist_follows_the_config():
    rc = load_robot_config(wd.DEFAULT_CONFIG)
    a, b = rc.servos
    swapped = dataclasses.replace(
        rc, servos=(dataclasses.replace(a, channel=b.channel), dataclasses.replace(b, channel=a.channel)),
        imu=dataclasses.replace(rc.imu, address=0x69))
    wires = wd.netlist(swapped)
    pins = _to_pi(wires)
    assert pins[("shoulder servo", "signal")] == 35 and pins[("elbow servo", "signal")] == 12
    jumper = next(w for w in wires if (w.part, w.terminal) == ("MPU6050", "AD0"))
    assert jumper.to_terminal == "VCC"  # 0x69
    gpio = dataclasses.replace(rc, pwm=dataclasses.replace(rc.pwm, backend="gpiozero",
                                                           pins=(13, 12)))
    pins = _to_pi(wd.netlist(gpio))
    assert pins[("shoulder servo", "signal")] == 33 and pins[("elbow servo", "signal")] == 32


@pytest.mark.parametrize("change, words", [
    (lambda rc: dataclasses.replace(rc, pwm=dataclasses.replace(rc.pwm, backend="pca9685")),
     "backend = 'pca9685' is not drawn"),
    (lambda rc: dataclasses.replace(rc, servos=(dataclasses.replace(rc.servos[0], channel=5),
                                                rc.servos[1])), "channel = 5 has no header pin"),
    (lambda rc: dataclasses.replace(rc, imu=dataclasses.replace(rc.imu, bus=3)),
     "[imu] bus = 3 is not on the header"),
])
def test_what_it_cannot_draw_is_one_clear_line(change, words):
    with pytest.raises(BadInput, match=re.escape(words)):
        wd.netlist(change(load_robot_config(wd.DEFAULT_CONFIG)))


@pytest.mark.needs("matplotlib", "plots")
def test_the_script_writes_the_png(tmp_path, capsys):
    out = tmp_path / "img" / "wiring.png"
    assert wd.main(["--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "examples" / "pi.toml").read_text().replace('"sysfs"', '"pca9685"'))
    assert wd.main(["--robot-config", str(bad), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pca9685" in err and not (tmp_path / "x.png").exists()


def test_the_docs_table_says_what_the_netlist_does():
    text = (ROOT / "docs" / "robot.md").read_text()
    section = text.split("## Wiring", 1)[1].split("\n## ", 1)[0]
    assert "img/wiring.png" in section and "bench/wiring_drawing.py" in section
    rows = [ln for ln in section.splitlines() if ln.startswith("|")]
    for w in wd.netlist():
        if w.to_part == wd.PI and isinstance(w.to_terminal, int):
            pin, name = w.to_terminal, wd.HEADER[w.to_terminal - 1]
            part = w.part.split()[0].lower()
            assert any(f"pin {pin}" in r and name in r and part in r.lower() for r in rows), w
