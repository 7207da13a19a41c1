"""Draw docs/lab_wiring.png, the lab rig's wiring (docs/lab.md; the pins are docs/firmware.md's).

Run: .venv/bin/python scripts/lab_wiring.py
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "lab_wiring.png"
RED = "#a22"

#: name: (x, y, width, height, title, lines, colour); y grows downwards (as the page reads).
BOXES = {
    "pc": (20, 40, 170, 115, "Lab PC (Linux)", ["pendubot rig-check", "pendubot hil", "dialout group,",
                                                   "rtprio + memlock limits"], "#eef3fb"),
    "ftdi": (250, 40, 170, 115, "USB-serial adapter", ["FTDI FT232R, 3.3 V TTL", "921600 8N1, /dev/ttyUSB0",
                                                        "latency_timer = 1 ms", "(16 ms by default)"], "#eef3fb"),
    "mcu": (480, 40, 210, 330, "STM32F407 Discovery", [], "#eef3fb"),
    "stage": (740, 40, 150, 75, "Output stage", ["op-amp on +-12 V", "(V - 1.5 V) * 10/3"], "#eef3fb"),
    "amp": (740, 160, 150, 90, "Motor amplifier", ["in -5 .. +5 V", "EN, 10 kOhm pull-down", "FAULT, open drain"],
            "#eef3fb"),
    "motor": (740, 300, 150, 60, "DC motor", ["drives the arm (psi)"], "#eef3fb"),
    "enc_a": (250, 250, 170, 60, "Arm encoder (GetA)", ["4096 lines, x4: 14 bits"], "#eef3fb"),
    "enc_b": (250, 340, 170, 60, "Pendulum encoder (GetB)", ["relative to the arm"], "#eef3fb"),
    "estop": (20, 250, 170, 75, "Emergency stop", ["mushroom switch: cuts", "the amplifier's supply"], "#fde8e8"),
}
#: (x, y, text) of the MCU's pins.
PINS = [(488, 100, "PA3 RX / PA2 TX (USART2)"), (488, 126, "GND"), (628, 84, "PA4 DAC"), (610, 200, "PD0 EN"),
        (610, 230, "PD1 FAULT"), (488, 285, "PE9 / PE11 (TIM1)"), (488, 345, "PB4 / PB5 (TIM3)"),
        (488, 318, "PD2 encoder alarm (optional)")]
#: (x0, y0, x1, y1, label, both ends)
WIRES = [(190, 95, 250, 95, "USB", True), (420, 95, 480, 95, "TX/RX", True),
         (420, 122, 480, 122, "GND", False), (690, 80, 740, 80, "0..3 V", False),
         (815, 115, 815, 160, "-5 .. +5 V", False), (690, 197, 740, 197, "", False), (740, 227, 690, 227, "", False),
         (815, 250, 815, 300, "motor leads", False), (420, 281, 480, 281, "A/B", False),
         (420, 370, 480, 341, "A/B", False)]


def main() -> None:
    fig, ax = plt.subplots(figsize=(11, 6))
    ax.set(xlim=(0, 910), ylim=(470, 0))
    ax.axis("off")
    for x, y, w, h, title, lines, colour in BOXES.values():
        edge = RED if colour != "#eef3fb" else "#335"
        ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0,rounding_size=6", fc=colour, ec=edge, lw=1.5))
        ax.text(x + w / 2, y + 18, title, ha="center", weight="bold", color=edge if edge == RED else "k")
        for i, line in enumerate(lines):
            ax.text(x + w / 2, y + 38 + 16 * i, line, ha="center", fontsize=9,
                    color=RED if "latency_timer" in line else "k")
    for x, y, text in PINS:
        ax.text(x, y, text, family="monospace", fontsize=8)
    for x0, y0, x1, y1, label, both in WIRES:
        ax.annotate("", (x1, y1), (x0, y0), arrowprops=dict(arrowstyle="<|-|>" if both else "-|>", color="#333"))
        if label:
            ax.text((x0 + x1) / 2 + (4 if x0 == x1 else 0), (y0 + y1) / 2 - 5, label, fontsize=8,
                    ha="left" if x0 == x1 else "center")
    ax.plot([190, 215, 215, 880, 880], [290, 290, 440, 440, 250], ls="--", color=RED)
    ax.text(225, 456, "E-stop: the amplifier's supply, independent of the firmware and the PC", color=RED, fontsize=9)
    ax.text(20, 20, "Pendubot lab rig: wiring (pins: docs/firmware.md)", weight="bold", fontsize=11)
    ax.text(20, 345, "Power the board up with\nboth links hanging still:\nthat position is count 0", fontsize=9,
            va="top")
    fig.tight_layout()
    fig.savefig(OUT, dpi=70)
    plt.close(fig)


if __name__ == "__main__":
    main()
