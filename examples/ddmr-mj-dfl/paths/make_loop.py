"""Writes loop.csv: a closed loop as a robot would log it (20 Hz, 2 mm of position noise, seeded).

An ellipse of semi-axes 1.5 m and 1 m driven at 0.8 m/s, starting at the paper's reference start
(2 m, 1 m) heading pi/6, so that the paper's robot starts reach it as they reach the circle.
"""

import pathlib

import numpy as np

A, B, SPEED, RATE, NOISE = 1.5, 1.0, 0.8, 20.0, 0.002
START, HEADING = np.array([2.0, 1.0]), np.pi / 6


def main() -> None:
    s = np.linspace(0.0, 2 * np.pi, 200001)
    local = np.column_stack([A * np.cos(s), B * np.sin(s)])  # heads +y at s = 0
    turn = HEADING - np.pi / 2
    rotation = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    points = local @ rotation.T
    points += START - points[0]
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    period = arc[-1] / SPEED
    t = np.arange(0.0, period, 1.0 / RATE)
    x, y = np.interp(t * SPEED, arc, points[:, 0]), np.interp(t * SPEED, arc, points[:, 1])
    rng = np.random.default_rng(0)
    x, y = x + rng.normal(0.0, NOISE, len(t)), y + rng.normal(0.0, NOISE, len(t))
    rows = np.column_stack(
        [np.append(t, period), np.append(x, x[0]), np.append(y, y[0])]
    )  # closed: the first point again
    out = pathlib.Path(__file__).with_name("loop.csv")
    np.savetxt(out, rows, delimiter=",", header="t,x,y", comments="", fmt="%.6f")


if __name__ == "__main__":
    main()
