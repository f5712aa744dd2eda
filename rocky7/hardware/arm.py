"""Rocky 7's arm as hardware: its geometry, joint angles and forward kinematics (section 4.5, Fig. 9).

Neutral definitions that the world (what the arm physically does at the true pose) and the onboard software
(the inverse solution, :mod:`rocky7.rover.arm`, whose module docstring derives the geometry from eqs. 1-9)
both import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rocky7.constants import ARM_REACH, MAX_DIG_DEPTH

Z = np.array([0.0, 0.0, 1.0])



@dataclass(frozen=True)
class ArmGeometry:
    """Arm dimensions and limits (rover frame: x forward, y left, z up, origin on the ground at the centre)."""

    shoulder: tuple[float, float, float] = (0.255, 0.085, 0.23)  # [m] project choice, see module docstring
    length: float = ARM_REACH  # [m] Table 1, arm reach 33 cm: shoulder to scoop hub
    phi_limits: tuple[float, float] = (math.radians(-100.0), math.radians(100.0))  # [rad] project choice:
    # the plane may tilt 10 deg past horizontal on either side (stowing needs -90 deg)
    theta_limits: tuple[float, float] = (0.0, math.radians(90.0))  # [rad] project choice: from straight ahead
    # to perpendicular; reaching back under the chassis is excluded
    max_dig_depth: float = MAX_DIG_DEPTH  # [m] section 2 / 5, 10 cm below the surface
    min_approach_elevation: float = math.radians(2.0)  # [rad] project choice: a flatter approach line meets
    # the shoulder's height metres away (0.23 m / tan 2 deg = 6.6 m) and eq. 1 becomes ill-conditioned


@dataclass(frozen=True)
class PlanarPose:
    """The vehicle as the arm equations see it: centre on the ground and heading (level vehicle).

    x, y : [m] site frame; z : [m] ground height under the centre; heading : [rad] from +x, CCW.
    """

    x: float
    y: float
    z: float
    heading: float

    @property
    def forward(self) -> np.ndarray:
        return np.array([math.cos(self.heading), math.sin(self.heading), 0.0])

    @property
    def left(self) -> np.ndarray:
        return np.array([-math.sin(self.heading), math.cos(self.heading), 0.0])

    def to_site(self, p_rover: np.ndarray) -> np.ndarray:
        """Rover-frame point (3,) [m] -> site frame (3,) [m]."""
        p = np.asarray(p_rover, dtype=float)
        return np.array([self.x, self.y, self.z]) + p[0] * self.forward + p[1] * self.left + p[2] * Z


@dataclass(frozen=True)
class ArmJoints:
    phi: float  # [rad] shoulder joint 1, arm plane about the forward axis (0 = vertical plane, + = left)
    theta: float  # [rad] shoulder joint 2, link from the forward axis toward the plane's down side
    sigma: float  # [rad] end-effector (scoop) axis from the link, in the arm plane


@dataclass(frozen=True)
class ArmState:
    """Forward kinematics result, all in the site frame."""

    shoulder: np.ndarray  # (3,) [m]
    tool: np.ndarray  # (3,) [m] scoop hub / spectrometer aperture
    approach: np.ndarray  # (3,) unit: end-effector axis (the spectrometer's line of sight)
    link: np.ndarray  # (3,) unit: shoulder -> tool
    plane_normal: np.ndarray  # (3,) unit: the scoops' rotation axis


def forward_kinematics(pose: PlanarPose, joints: ArmJoints, arm: ArmGeometry = ArmGeometry()) -> ArmState:
    """Tool point and approach direction from the vehicle pose and the joint angles."""
    f, lft = pose.forward, pose.left
    q = pose.to_site(np.array(arm.shoulder))
    e = math.sin(joints.phi) * lft - math.cos(joints.phi) * Z  # arm plane's "down" side
    link = math.cos(joints.theta) * f + math.sin(joints.theta) * e
    ang = joints.theta + joints.sigma
    approach = math.cos(ang) * f + math.sin(ang) * e
    return ArmState(shoulder=q, tool=q + arm.length * link, approach=approach, link=link,
                    plane_normal=np.cross(f, e))


STOWED = ArmJoints(phi=math.radians(-90.0), theta=math.radians(90.0), sigma=0.0)  # across the chassis front

