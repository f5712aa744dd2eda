"""ORACLE perception: left / centre / right hazards from ground truth (rocky7/world/oracle.py)."""

import math

import numpy as np
import pytest

from rocky7.world.oracle import OraclePerception


def rocks(lst, base=None):
    def f(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        z = np.zeros_like(x) if base is None else base(x, y)
        for cx, cy, r, h in lst:
            z = np.where((x - cx) ** 2 + (y - cy) ** 2 <= r * r, z + h, z)
        return z
    return f


def blocked(c):
    return tuple(r.blocked() for r in (c.left, c.centre, c.right))


def test_regions_front():
    # the vehicle's front end is 0.305 m ahead of its centre; the centre region 0.49 m wide, 0.5 m deep
    assert blocked(OraclePerception(rocks([(0.6, 0.0, 0.1, 0.3)])).classify(0, 0, 0)) == (False, True, False)
    assert blocked(OraclePerception(rocks([(0.7, 0.5, 0.1, 0.3)])).classify(0, 0, 0)) == (True, False, False)
    assert blocked(OraclePerception(rocks([(0.7, -0.5, 0.1, 0.3)])).classify(0, 0, 0)) == (False, False, True)
    # beyond 0.5 m from the front end: not in any region
    assert blocked(OraclePerception(rocks([(0.9, 0.0, 0.05, 0.3)])).classify(0, 0, 0)) == (False, False, False)
    # outside the 120 deg field of view: at 0.1 m ahead the sides reach only 0.17 m from the centre line
    assert blocked(OraclePerception(rocks([(0.42, 0.6, 0.05, 0.3)])).classify(0, 0, 0)) == (False, False, False)


def test_low_rocks_and_slopes_are_not_hazards():
    assert blocked(OraclePerception(rocks([(0.6, 0.0, 0.1, 0.10)])).classify(0, 0, 0)) == (False, False, False)
    slope = lambda x, y: 0.3 * np.asarray(x, float)  # noqa: E731
    assert blocked(OraclePerception(slope).classify(0, 0, 0)) == (False, False, False)
    # a hazard on a slope is still seen above the fitted ground
    assert blocked(OraclePerception(rocks([(0.6, 0.0, 0.1, 0.25)], slope)).classify(0, 0, 0)) == (False, True, False)
    # fuzzy: 0.5 at the 16 cm threshold
    c = OraclePerception(rocks([(0.6, 0.0, 0.1, 0.16)])).classify(0, 0, 0)
    assert c.centre.obstacle == pytest.approx(0.5, abs=0.02)


def test_rear_cameras_look_backward_with_their_own_left():
    o = OraclePerception(rocks([(-0.7, -0.5, 0.1, 0.3)]))
    # facing east, the rear cameras look west: the rock south-west is on their left
    assert blocked(o.classify(0, 0, 0, cameras="rear")) == (True, False, False)
    assert blocked(o.classify(0, 0, 0, cameras="front")) == (False, False, False)
    with pytest.raises(ValueError):
        o.classify(0, 0, 0, cameras="side")


def test_rotated_pose():
    o = OraclePerception(rocks([(0.0, 0.6, 0.1, 0.3)]))
    assert blocked(o.classify(0, 0, math.pi / 2)) == (False, True, False)


def test_outside_the_site_is_unknown_not_clear():
    o = OraclePerception(rocks([]), bounds=(0.0, 0.0, 5.0, 5.0))
    c = o.classify(4.8, 2.5, 0.0)
    assert c.centre.unknown == 1.0 and c.centre.blocked()
    assert "outside the site" in c.reason
    inside = o.classify(2.5, 2.5, 0.0)
    assert inside.centre.unknown == 0.0 and inside.reason is None
    assert o.label == "oracle"
