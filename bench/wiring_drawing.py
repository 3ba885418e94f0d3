"""The wiring drawn from the robot config the Pi reads (so the picture never drifts from it):
the Raspberry Pi 3's 40-pin header, the two servos, the MPU6050, the servo supply and the
Pi's power bank.

    .venv/bin/python bench/wiring_drawing.py [--robot-config FILE.toml] [--out docs/img/wiring.png]

:func:`netlist` is the wiring as data: which terminal goes to which, every header pin
taken from the config (``examples/pi.toml`` by default: the servos' PWM channels and the
``[pwm]`` backend, the ``[imu]`` bus and address) through the code's own maps (the
channels' GPIOs: :data:`onearm.hardware.pwm.PWM_2CHAN_BCM`; the two addresses:
:data:`onearm.sensing.mpu6050_spec.ADDRESSES`). The drawing draws that list and nothing
else. The sysfs and gpiozero backends are drawn; a PCA9685 board is not.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = ROOT / "examples" / "pi.toml"

#: The Pi 3's 40-pin header: the name of physical pin n at index n - 1 (odd pins in one
#: row, even pins at the board's edge; pin 1 at the end away from the USB ports).
HEADER = ("3V3", "5V", "GPIO2", "5V", "GPIO3", "GND", "GPIO4", "GPIO14", "GND", "GPIO15",
          "GPIO17", "GPIO18", "GPIO27", "GND", "GPIO22", "GPIO23", "3V3", "GPIO24", "GPIO10",
          "GND", "GPIO9", "GPIO25", "GPIO11", "GPIO8", "GND", "GPIO7", "GPIO0", "GPIO1",
          "GPIO5", "GND", "GPIO6", "GPIO12", "GPIO13", "GND", "GPIO19", "GPIO16", "GPIO26",
          "GPIO20", "GND", "GPIO21")
#: The second function of the GPIOs this robot may use (shown beside the BCM name).
FUNCTION = {"GPIO2": "SDA1", "GPIO3": "SCL1", "GPIO12": "PWM0", "GPIO13": "PWM1",
            "GPIO18": "PWM0", "GPIO19": "PWM1"}
#: The header's I2C buses: bus number to the (SDA, SCL) BCM GPIOs (/dev/i2c-1).
I2C_BCM = {1: (2, 3)}

PI = "Pi"  # the part name of the header's pins (their terminal is the physical pin number)
SERVO_PARTS = ("shoulder servo", "elbow servo")
MPU, SUPPLY, BATTERY, CAP, BANK = "MPU6050", "regulator/BEC", "9 V battery", "capacitor", \
    "power bank"


@dataclass(frozen=True)
class Wire:
    """One wire: from ``part``'s ``terminal`` to ``to_part``'s ``to_terminal`` (a physical
    header pin number when ``to_part`` is :data:`PI`), in ``colour`` (a matplotlib colour:
    the servo leads' own orange, red and brown)."""

    part: str
    terminal: str
    to_part: str
    to_terminal: str | int
    colour: str


def physical_pin(bcm: int) -> int:
    """The header pin (1..40) of BCM GPIO ``bcm``."""
    return HEADER.index(f"GPIO{bcm}") + 1


def pin_label(pin: int) -> str:
    """``GPIO18 / PWM0`` for a GPIO pin, the supply's name (``GND``, ``3V3``) otherwise."""
    name = HEADER[pin - 1]
    return f"{name} / {FUNCTION[name]}" if name in FUNCTION else name


def _nearest(kind: str, after: int) -> int:
    """The first ``kind`` pin (``GND``, ``3V3``) below pin ``after`` in the same row of the
    header (so the wires beside it never cross)."""
    return next(n for n in range(after + 2, 41, 2) if HEADER[n - 1] == kind)


def servo_gpios(rc) -> tuple[int, ...]:
    """The BCM GPIO of each servo's signal (shoulder, elbow) under ``rc``'s ``[pwm]``."""
    from onearm.errors import BadInput
    from onearm.hardware.pwm import PWM_2CHAN_BCM

    if rc.pwm.backend == "gpiozero":
        return tuple(rc.pwm.pins)
    if rc.pwm.backend != "sysfs":
        raise BadInput(f"{rc.source}: [pwm] backend = {rc.pwm.backend!r} is not drawn: the "
                       "wiring drawing covers sysfs and gpiozero (a PCA9685's outputs are on "
                       "the board)")
    out = []
    for name, servo in zip(SERVO_PARTS, rc.servos):
        if not 0 <= servo.channel < len(PWM_2CHAN_BCM):
            raise BadInput(f"{rc.source}: the {name}'s channel = {servo.channel} has no header "
                           "pin with dtoverlay=pwm-2chan: give 0 (GPIO18) or 1 (GPIO19)")
        out.append(PWM_2CHAN_BCM[servo.channel])
    return tuple(out)


def netlist(rc=None) -> list[Wire]:
    """Every wire of the robot under robot config ``rc`` (a RobotConfig, a TOML path, or
    None: ``examples/pi.toml``)."""
    from onearm.errors import BadInput
    from onearm.robots.pi.config import load_robot_config
    from onearm.sensing.mpu6050_spec import ADDRESSES

    rc = load_robot_config(DEFAULT_CONFIG if rc is None else rc)
    if rc.imu.bus not in I2C_BCM:
        raise BadInput(f"{rc.source}: [imu] bus = {rc.imu.bus} is not on the header's pins: "
                       "the drawing knows bus 1 (SDA pin 3, SCL pin 5)")
    sda, scl = (physical_pin(g) for g in I2C_BCM[rc.imu.bus])
    imu_gnd = _nearest("GND", scl)
    imu_vcc = _nearest("3V3", imu_gnd)
    wires = [Wire(MPU, "VCC", PI, imu_vcc, "crimson"),
             Wire(MPU, "GND", PI, imu_gnd, "black"),
             Wire(MPU, "SCL", PI, scl, "forestgreen"),
             Wire(MPU, "SDA", PI, sda, "royalblue"),
             Wire(MPU, "AD0", MPU, "GND" if rc.imu.address == ADDRESSES[0] else "VCC", "0.35")]
    for name, gpio in zip(SERVO_PARTS, servo_gpios(rc)):
        wires += [Wire(name, "signal", PI, physical_pin(gpio), "darkorange"),
                  Wire(name, "+", SUPPLY, "out +", "red"),
                  Wire(name, "-", SUPPLY, "out -", "saddlebrown")]
    common = min(n for n in range(2, 41, 2) if HEADER[n - 1] == "GND")  # the even row's
    wires += [Wire(SUPPLY, "out -", PI, common, "black"),
              Wire(CAP, "+", SUPPLY, "out +", "red"),
              Wire(CAP, "-", SUPPLY, "out -", "saddlebrown"),
              Wire(BATTERY, "+", SUPPLY, "in +", "red"),
              Wire(BATTERY, "-", SUPPLY, "in -", "black"),
              Wire(BANK, "USB", PI, "micro-USB", "0.45")]
    return wires


# -- the drawing (units: the header's pitch, 2.54 mm; y up, pin 1 at y = 0) -------------------
PAD = 0.4  # half a pad's side


def pad_xy(pin: int) -> tuple[float, float]:
    """Centre of a header pin: odd pins at x = 0, even at x = 1, a row per pair."""
    return float((pin - 1) % 2), -float((pin - 1) // 2)


def _edge(pin: int, side: int) -> tuple[float, float]:
    """The point of a pad's left (side -1) or right (side +1) edge where a wire lands."""
    x, y = pad_xy(pin)
    return x + side * PAD, y


def _route_to_pad(start, pin: int, side: int, lane: float):
    """Points from ``start`` (a component's terminal on ``side`` of the header: -1 left,
    +1 right) to ``pin``: straight in when the pin is in the row on that side, else under the
    header (at ``lane``) and in from the other side."""
    x, y = pad_xy(pin)
    pin_side = -1 if x == 0 else 1
    if pin_side == side:
        return [start, (start[0], y) if start[1] != y else start, _edge(pin, side)]
    out = (x + pin_side * 1.2, y)
    return [start, (side * 2.2 + 0.5, start[1]), (side * 2.2 + 0.5, lane), (out[0], lane),
            out, _edge(pin, pin_side)]


def draw(wires: list[Wire], out: Path, title: str) -> None:
    """Draw ``wires`` (a :func:`netlist`) to the PNG ``out``: the header's pads numbered,
    every used pin named, each wire in its colour from terminal to pin."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch, Rectangle

    fig, ax = plt.subplots(figsize=(11.5, 10.0))
    ax.set_aspect("equal")
    ax.axis("off")
    fs = 10.5

    def box(x0, y0, x1, y1, fc, ec="0.25", r=0.3, z=1):
        ax.add_patch(FancyBboxPatch((x0, y0), x1 - x0, y1 - y0, boxstyle=f"round,pad=0,"
                                    f"rounding_size={r}", fc=fc, ec=ec, lw=1.2, zorder=z))

    def wire(points, colour, lw=2.4, z=3):
        xs, ys = zip(*points)
        ax.plot(xs, ys, color=colour, lw=lw, solid_capstyle="round", solid_joinstyle="round",
                zorder=z)

    def dot(x, y, colour):
        ax.plot([x], [y], "o", color=colour, ms=6, zorder=6)

    to_pi = {(w.part, w.terminal): w.to_terminal for w in wires if w.to_part == PI}
    used = {p: w for w in wires if w.to_part == PI and isinstance(p := w.to_terminal, int)}

    # the Pi: board, header pads (numbered), a label on every used pin
    box(-7.0, -21.6, 8.0, 1.9, "#dcefdc", ec="#3f7f3f")
    ax.text(-6.6, 1.2, "Raspberry Pi 3 Model B", fontsize=fs + 1.5, weight="bold", va="center")
    ax.text(0.5, -20.35, "the 40-pin header from above: physical pin numbers,\nBCM names; "
            "pin 1 is at the end away from the USB ports", fontsize=fs - 2, ha="center",
            va="top", color="0.25")
    for pin in range(1, 41):
        x, y = pad_xy(pin)
        w = used.get(pin)
        ax.add_patch(Rectangle((x - PAD, y - PAD), 2 * PAD, 2 * PAD, zorder=4,
                               fc="white" if w else "0.86", ec=w.colour if w else "0.6",
                               lw=2.0 if w else 0.8))
        ax.text(x, y, str(pin), ha="center", va="center", fontsize=6.5, zorder=5,
                weight="bold" if w else "normal", color="black" if w else "0.45")
        if w:
            side = -1 if x == 0 else 1
            ax.text(x + side * (PAD + 0.25), y + 0.1, pin_label(pin), fontsize=fs - 0.5,
                    ha="right" if side < 0 else "left", va="bottom", zorder=5)
    fives = [n for n in range(1, 41) if HEADER[n - 1] == "5V"]
    x5, y5 = pad_xy(fives[0])
    ax.text(x5 + PAD + 0.25, (y5 + pad_xy(fives[-1])[1]) / 2,
            f"{', '.join(map(str, fives))}: 5V (not for the servos)", fontsize=fs - 1.5,
            color="0.4", va="center", style="italic")
    # the power bank into the micro-USB socket on the board's top edge
    box(3.0, 3.6, 8.8, 5.8, "#e8e8f4")
    ax.text(5.9, 4.7, "USB power bank\n5 V, 2.1 A (the Pi)", ha="center", va="center",
            fontsize=fs)
    ax.add_patch(Rectangle((5.3, 1.55), 1.2, 0.7, fc="0.55", ec="0.2", zorder=4))
    wire([(5.9, 3.6), (5.9, 2.25)], "0.45", lw=4)
    ax.text(6.75, 1.2, "micro-USB", fontsize=fs - 1.5, va="center", color="0.25")

    # the MPU6050 breakout, top left: pins along its bottom edge, wires down then right
    mpu_pins = ("VCC", "GND", "SCL", "SDA", "XDA", "XCL", "AD0", "INT")
    x_pin = {n: -20.5 + k for k, n in enumerate(mpu_pins)}
    box(-21.2, 3.0, -12.8, 8.0, "#1f5fa6", ec="#0d2f55")
    ax.text(-17.0, 7.45, "MPU6050 (GY-521)", ha="center", va="center", color="white",
            fontsize=fs + 1, weight="bold")
    ax.text(-17.0, 6.75, "flat: x forward, y left, z up", ha="center", va="center", color="white",
            fontsize=fs - 1.5)
    for n, x in x_pin.items():
        ax.plot([x], [3.0], "o", ms=7, mfc="gold", mec="0.2", zorder=5)
        ax.text(x, 3.35, n, rotation=90, ha="center", va="bottom", color="white",
                fontsize=fs - 1)
    jumper = next(w for w in wires if w.part == MPU and w.to_part == MPU)
    xa, xb = x_pin[jumper.terminal], x_pin[jumper.to_terminal]
    wire([(xa, 4.55), (xa, 5.05), (xb, 5.05), (xb, 4.55)], "white", lw=1.6, z=5)
    ax.text(-17.0, 5.25, f"{jumper.terminal} to {jumper.to_terminal}: "
            f"I2C address {'0x68' if jumper.to_terminal == 'GND' else '0x69'}",
            ha="center", va="bottom", color="white", fontsize=fs - 1.5)
    for w in wires:
        if w.part == MPU and w.to_part == PI:
            wire(_route_to_pad((x_pin[w.terminal], 3.0), w.to_terminal, -1, -19.8), w.colour)

    # the servos: each on the side of its signal pin's row (the other side if both pins
    # are in one row), at the pin's height and below the MPU6050's wires
    y_plus, y_minus = -23.0, -28.0
    lanes = iter((-19.8, -20.1))
    plus_x, minus_x = [], []
    sides = [1 if pad_xy(to_pi[(n, "signal")])[0] else -1 for n in SERVO_PARTS]
    if sides[0] == sides[1]:
        sides[1] = -sides[0]
    y_mpu = min(pad_xy(w.to_terminal)[1] for w in wires if w.part == MPU and w.to_part == PI)
    for k, (name, side) in enumerate(zip(SERVO_PARTS, sides)):
        pin = to_pi[(name, "signal")]
        y = min(pad_xy(pin)[1], y_mpu - 3.0) if side < 0 else pad_xy(pin)[1]
        xc = side * 13.0 + (1 if side > 0 else 0)  # the connector's face toward the Pi
        body = (xc + side * 1.0, xc + side * 6.6)
        box(min(body), y - 2.2, max(body), y + 1.2, "#3a6ea5", ec="#173355")
        ax.text(sum(body) / 2, y - 0.15, f"{name}\n(servo {k + 1}, SG90)", ha="center",
                va="center", color="white", fontsize=fs + 0.5, weight="bold")
        leads = {"signal": y, "+": y - 0.6, "-": y - 1.2}
        colours = {w.terminal: w.colour for w in wires if w.part == name}
        for t, yl in leads.items():
            wire([(xc, yl), (body[0], yl)], colours[t], lw=2.0)
        ax.add_patch(Rectangle((min(xc, xc + side * 0.35), y - 1.45), 0.35, 1.7, fc="0.15",
                               zorder=4))
        ax.text(sum(body) / 2, y - 2.45, "orange: signal\nred: +, brown: -", ha="center",
                va="top", fontsize=fs - 1.5, color="0.25")
        wire(_route_to_pad((xc, y), pin, side, next(lanes)), colours["signal"])
        # + and - down to the supply's rails (+ farther from the connector: no crossing)
        xp, xm = xc - side * 2.0, xc - side * 1.4
        wire([(xc, leads["+"]), (xp, leads["+"]), (xp, y_plus)], colours["+"])
        wire([(xc, leads["-"]), (xm, leads["-"]), (xm, y_minus)], colours["-"])
        dot(xp, y_plus, colours["+"])
        dot(xm, y_minus, colours["-"])
        plus_x.append(xp)
        minus_x.append(xm)

    # the Pi's ground to the supply's minus: out along the even row, round the right servo
    gnd = next(w for w in wires if w.part == SUPPLY and w.to_part == PI)
    x_far = 22.0
    wire([_edge(gnd.to_terminal, 1), (x_far, pad_xy(gnd.to_terminal)[1]), (x_far, y_minus)],
         gnd.colour)
    ax.text(x_far - 0.3, pad_xy(gnd.to_terminal)[1] - 0.5, "common ground", ha="right",
            va="top", fontsize=fs - 1, color="0.2")
    minus_x.append(x_far)
    wire([(min(plus_x), y_plus), (max(plus_x), y_plus)], "red", lw=3.2)
    wire([(min(minus_x), y_minus), (max(minus_x), y_minus)], "saddlebrown", lw=3.2)
    ax.text(min(plus_x) + 0.4, y_plus + 0.25, "+5-6 V to the servos", fontsize=fs - 0.5,
            color="red", va="bottom")
    ax.text(min(minus_x) + 0.8, y_minus - 0.3, "GND: the servos, the supply and the Pi "
            "(common)", fontsize=fs - 0.5, color="saddlebrown", va="top")

    # regulator/BEC between the rails, the 9 V battery into it, the capacitor across it
    box(-3.0, -26.9, 4.4, -24.1, "#f2e6c8")
    ax.text(0.7, -25.5, "5-6 V regulator / BEC\n(2 A or more)", ha="center", va="center",
            fontsize=fs - 0.5)
    wire([(3.4, -24.1), (3.4, y_plus)], "red")
    dot(3.4, y_plus, "red")
    wire([(3.4, -26.9), (3.4, y_minus)], "saddlebrown")
    dot(3.4, y_minus, "saddlebrown")
    box(-9.8, -26.9, -5.6, -24.1, "#ececec")
    ax.text(-7.7, -25.5, "9 V\nbattery", ha="center", va="center", fontsize=fs, weight="bold")
    wire([(-5.6, -24.9), (-3.0, -24.9)], "red")
    wire([(-5.6, -26.1), (-3.0, -26.1)], "black")
    ax.text(-4.3, -24.75, "in +", ha="center", va="bottom", fontsize=fs - 2)
    ax.text(-4.3, -26.25, "in -", ha="center", va="top", fontsize=fs - 2)
    xcap = 6.8
    wire([(xcap, y_plus), (xcap, -25.25)], "red", lw=1.8)
    wire([(xcap, -25.75), (xcap, y_minus)], "saddlebrown", lw=1.8)
    ax.plot([xcap - 0.6, xcap + 0.6], [-25.25] * 2, color="0.1", lw=2.5, zorder=4)
    ax.plot([xcap - 0.6, xcap + 0.6], [-25.75] * 2, color="0.1", lw=2.5, zorder=4)
    dot(xcap, y_plus, "red")
    dot(xcap, y_minus, "saddlebrown")
    ax.text(xcap + 0.9, -25.5, "100-470 µF\nnear the\nservos",
            fontsize=fs - 1.5, va="center")

    ax.set_title(title, fontsize=fs + 1, loc="left")
    ax.set_xlim(-22.0, 22.6)
    ax.set_ylim(-29.8, 8.6)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot-config", type=Path, default=DEFAULT_CONFIG,
                    help="the robot TOML to draw (default: examples/pi.toml)")
    ap.add_argument("--out", type=Path, default=Path("docs/img/wiring.png"))
    args = ap.parse_args(argv)
    from onearm.errors import OnearmError
    from onearm.robots.pi.config import load_robot_config

    try:
        rc = load_robot_config(args.robot_config)
        wires = netlist(rc)
    except OnearmError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    imu = rc.imu
    source = args.robot_config.resolve()
    where = source.relative_to(ROOT) if source.is_relative_to(ROOT) else args.robot_config
    draw(wires, args.out, f"wiring from {where}: [pwm] backend {rc.pwm.backend}, "
         f"[imu] bus {imu.bus} at {imu.address:#04x}")
    print(f"figure: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
