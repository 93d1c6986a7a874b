"""Dubins paths: the shortest way between two poses for a car that cannot turn tighter than `radius`.

Dubins (1957) showed the shortest path is one of six words of circular arcs (L left, R right) and straight
lines (S): LSL, RSR, LSR, RSL, RLR, LRL. Each word has a closed form (Shkel and Lumelsky 2001) in the frame
where the start is at the origin, the goal on the positive x-axis and lengths are divided by the radius.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
TWO_PI = 2.0 * math.pi


def mod2pi(angle: float) -> float:
    return angle - TWO_PI * math.floor(angle / TWO_PI)


@dataclass(frozen=True)
class DubinsPath:
    start: Tuple[float, float, float]       # x, y, heading
    word: str                               # e.g. "LSR"
    segments: Tuple[float, float, float]    # length of each letter's segment, in metres
    radius: float

    @property
    def length(self) -> float:
        return sum(self.segments)

    def pose_at(self, s: float) -> Tuple[float, float, float]:
        """The pose after driving arc length s (0 <= s <= length) along the path."""
        x, y, heading = self.start
        remaining = min(max(s, 0.0), self.length)
        for letter, length in zip(self.word, self.segments):
            d = min(remaining, length)
            x, y, heading = drive(x, y, heading, letter, d, self.radius)
            remaining -= d
            if remaining <= 0.0:
                break
        return x, y, heading

    def heading_at(self, s: np.ndarray) -> np.ndarray:
        """Heading (unwrapped: continuous along the path) at each arc length in s."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        heading = np.full(s.shape, self.start[2])
        begin = 0.0
        for letter, length in zip(self.word, self.segments):
            turn = {"L": 1.0, "R": -1.0, "S": 0.0}[letter] / self.radius
            heading += turn * np.clip(s - begin, 0.0, length)
            begin += length
        return heading


def drive(x: float, y: float, heading: float, letter: str, d: float, radius: float):
    """Pose after driving d metres straight ('S') or on a left/right circle of the given radius."""
    if letter == "S":
        return x + d * math.cos(heading), y + d * math.sin(heading), heading
    sign = 1.0 if letter == "L" else -1.0
    new_heading = heading + sign * d / radius
    # The chord of an arc: the centre is a radius to the side of the car.
    x += sign * radius * (math.sin(new_heading) - math.sin(heading))
    y -= sign * radius * (math.cos(new_heading) - math.cos(heading))
    return x, y, new_heading


def word_segments(word: str, alpha: float, beta: float, d: float) -> Optional[Tuple[float, float, float]]:
    """Normalised segment lengths (t, p, q) of `word` from heading alpha at the origin to heading beta at
    (d, 0), unit radius; None when the word has no solution."""
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    cab = math.cos(alpha - beta)
    if word == "LSL":
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
        if p2 < 0:
            return None
        theta = math.atan2(cb - ca, d + sa - sb)
        return mod2pi(theta - alpha), math.sqrt(p2), mod2pi(beta - theta)
    if word == "RSR":
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
        if p2 < 0:
            return None
        theta = math.atan2(ca - cb, d - sa + sb)
        return mod2pi(alpha - theta), math.sqrt(p2), mod2pi(theta - beta)
    if word == "LSR":
        p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
        if p2 < 0:
            return None
        p = math.sqrt(p2)
        theta = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        return mod2pi(theta - alpha), p, mod2pi(theta - beta)
    if word == "RSL":
        p2 = -2.0 + d * d + 2.0 * cab - 2.0 * d * (sa + sb)
        if p2 < 0:
            return None
        p = math.sqrt(p2)
        theta = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        return mod2pi(alpha - theta), p, mod2pi(beta - theta)
    if word == "RLR":
        c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
        if abs(c) > 1.0:
            return None
        theta = math.atan2(ca - cb, d - sa + sb)
        p = mod2pi(TWO_PI - math.acos(c))
        t = mod2pi(alpha - theta + p / 2.0)
        return t, p, mod2pi(alpha - beta - t + p)
    if word == "LRL":
        c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
        if abs(c) > 1.0:
            return None
        theta = math.atan2(ca - cb, d + sa - sb)
        p = mod2pi(TWO_PI - math.acos(c))
        t = mod2pi(-alpha - theta + p / 2.0)
        return t, p, mod2pi(beta - alpha - t + p)
    raise ValueError(f"unknown Dubins word {word!r}")


def all_paths(start, goal, radius: float):
    """Every word that connects start to goal (poses x, y, heading), as DubinsPaths."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dx, dy) / radius
    phi = math.atan2(dy, dx) if d > 0 else 0.0
    alpha, beta = mod2pi(start[2] - phi), mod2pi(goal[2] - phi)
    paths = []
    for word in WORDS:
        segments = word_segments(word, alpha, beta, d)
        if segments is not None:
            paths.append(DubinsPath(tuple(start), word, tuple(radius * s for s in segments), radius))
    return paths


def shortest_path(start, goal, radius: float) -> DubinsPath:
    """The shortest Dubins path from pose `start` to pose `goal` (x, y, heading)."""
    return min(all_paths(start, goal, radius), key=lambda path: path.length)
