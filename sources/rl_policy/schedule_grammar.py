"""A seeded grammar of velocity-command schedules: the wide LOCO rollout plan.

The fixed LOCO set (``loco_rollouts.json``) is a hand-written list; a benchmark library at
the CHOREO paper's scale needs a thousand and more rollouts, so they are drawn. Each kind
below is a small production (speeds, turns in place and while walking, curves, stop-and-go,
side steps, backwards, diagonals); its parameters come from a generator seeded with
(plan seed, index), so rollout ``i`` is the same whatever the plan's count and a smaller
plan is a prefix of a larger one (a reduced build's rollouts are reused by the full build).

Ranges stay inside what the fixed set shows the LOCO policy tracks (forward at most
0.8 m/s, backward 0.6, sideways 0.5, yaw 1.0 rad/s) and clear of the labelling rule's
thresholds (:data:`~skillmotion_sources.rl_policy.schedule.SLOW_MPS`, ``FAST_MPS``, ``TURN_RATE``),
so a drawn value never sits on the edge between two labels. Labels come from
:func:`~skillmotion_sources.rl_policy.schedule.describe`, the rule every rollout is labelled by.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from skillmotion_sources.rl_policy.schedule import Command, CommandSchedule

SPEEDS = {"slow": (0.15, 0.3), "normal": (0.4, 0.6), "fast": (0.7, 0.8)}  # m/s forward, per speed word
BACKWARD = {"slow": (0.15, 0.3), "normal": (0.4, 0.55)}  # m/s backward (the policy is slower backwards)
SIDE_MPS = (0.15, 0.45)
TURN_IN_PLACE = (0.3, 1.0)  # rad/s
TURN_WALKING = (0.5, 0.8)  # rad/s while walking: a turn
CURVE = (0.2, 0.45)  # rad/s while walking: a curve (still above TURN_RATE, so labelled a turn while walking)
PIECE_S = (3.0, 5.0)  # a single moving piece
HALF_S = (2.0, 3.0)  # each piece of a two-piece schedule
PAUSE_S = (0.5, 1.5)  # the stop of stop-and-go
STAND_S = (0.5, 1.0)  # the standing start and stop
CRUISE_P = 0.25  # share of single-kind schedules with no standing start and stop (they end walking)


def _u(rng: np.random.Generator, lo_hi: tuple[float, float], digits: int = 2) -> float:
    return round(float(rng.uniform(*lo_hi)), digits)


def _duration(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return round(float(rng.uniform(*lo_hi)) * 2) / 2  # half seconds: readable schedules


def _sign(rng: np.random.Generator) -> float:
    return 1.0 if rng.random() < 0.5 else -1.0


def _framed(rng: np.random.Generator, *pieces: Command, cruise: bool = True) -> CommandSchedule:
    """Standing start and stop (or, for a share of single-piece kinds, none: the clip ends walking)."""
    if cruise and rng.random() < CRUISE_P:
        return CommandSchedule.of(*pieces)
    return CommandSchedule.of(*pieces, stand_start_s=_duration(rng, STAND_S), stand_end_s=_duration(rng, STAND_S))


def _speed(rng: np.random.Generator, word: str | None = None) -> float:
    word = word or str(rng.choice(list(SPEEDS)))
    return _u(rng, SPEEDS[word])


def walk(rng: np.random.Generator) -> CommandSchedule:
    """Forward at a slow, normal or fast speed."""
    return _framed(rng, Command(_duration(rng, PIECE_S), vx=_speed(rng)))


def speed_change(rng: np.random.Generator) -> CommandSchedule:
    """Forward, then forward at another speed word (accelerate or decelerate)."""
    a, b = (str(w) for w in rng.choice(list(SPEEDS), size=2, replace=False))
    return _framed(rng, Command(_duration(rng, HALF_S), vx=_speed(rng, a)),
                   Command(_duration(rng, HALF_S), vx=_speed(rng, b)), cruise=False)


def backward(rng: np.random.Generator) -> CommandSchedule:
    """Backward, slow or normal."""
    word = str(rng.choice(list(BACKWARD)))
    return _framed(rng, Command(_duration(rng, PIECE_S), vx=-_u(rng, BACKWARD[word])))


def side_step(rng: np.random.Generator) -> CommandSchedule:
    """Sideways, left or right."""
    return _framed(rng, Command(_duration(rng, PIECE_S), vy=_sign(rng) * _u(rng, SIDE_MPS)))


def turn_in_place(rng: np.random.Generator) -> CommandSchedule:
    """Yaw only, left or right."""
    return _framed(rng, Command(_duration(rng, PIECE_S), yaw_rate=_sign(rng) * _u(rng, TURN_IN_PLACE)))


def turn_while_walking(rng: np.random.Generator) -> CommandSchedule:
    """Walking with a strong yaw rate; one in five walks backward while turning."""
    yaw = _sign(rng) * _u(rng, TURN_WALKING)
    if rng.random() < 0.2:
        return _framed(rng, Command(_duration(rng, PIECE_S), vx=-_u(rng, BACKWARD["slow"]), yaw_rate=0.8 * yaw))
    return _framed(rng, Command(_duration(rng, PIECE_S), vx=_u(rng, (0.3, 0.5)), yaw_rate=yaw))


def curve(rng: np.random.Generator) -> CommandSchedule:
    """A constant forward speed with a gentle yaw rate, held longer: an arc."""
    return _framed(rng, Command(_duration(rng, (4.0, 6.0)), vx=_u(rng, (0.3, 0.6)),
                                yaw_rate=_sign(rng) * _u(rng, CURVE)))


def walk_into_turn(rng: np.random.Generator) -> CommandSchedule:
    """Forward, then a turn in place."""
    return _framed(rng, Command(_duration(rng, HALF_S), vx=_speed(rng, "normal")),
                   Command(_duration(rng, HALF_S), yaw_rate=_sign(rng) * _u(rng, (0.5, 0.9))), cruise=False)


def stop_and_go(rng: np.random.Generator) -> CommandSchedule:
    """Forward, a standing pause, forward again (at the same or another speed word)."""
    return _framed(rng, Command(_duration(rng, HALF_S), vx=_speed(rng)), Command(_duration(rng, PAUSE_S)),
                   Command(_duration(rng, HALF_S), vx=_speed(rng)), cruise=False)


def diagonal(rng: np.random.Generator) -> CommandSchedule:
    """Forward or backward and sideways at once, 35 to 55 degrees off the axis."""
    speed, angle = _u(rng, (0.3, 0.42)), np.radians(float(rng.uniform(35.0, 55.0)))
    fwd = 1.0 if rng.random() < 0.6 else -1.0
    return _framed(rng, Command(_duration(rng, PIECE_S), vx=round(fwd * speed * float(np.cos(angle)), 2),
                                vy=round(_sign(rng) * speed * float(np.sin(angle)), 2)))


KINDS: dict[str, Callable[[np.random.Generator], CommandSchedule]] = {
    "walk": walk, "speed_change": speed_change, "backward": backward, "side_step": side_step,
    "turn_in_place": turn_in_place, "turn_while_walking": turn_while_walking, "curve": curve,
    "walk_into_turn": walk_into_turn, "stop_and_go": stop_and_go, "diagonal": diagonal,
}


def kind_at(index: int) -> str:
    """Kinds take turns, so every kind appears once in any ``len(KINDS)`` consecutive rollouts."""
    return list(KINDS)[index % len(KINDS)]


def draw(seed: int, index: int) -> tuple[str, CommandSchedule, int]:
    """Rollout ``index`` of the plan seeded ``seed``: its kind, schedule and physics seed (initial joint noise)."""
    rng = np.random.default_rng([seed, index])
    kind = kind_at(index)
    schedule = KINDS[kind](rng)
    return kind, schedule, int(rng.integers(0, 2**31 - 1))
