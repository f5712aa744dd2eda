"""Physical facts of Rocky 7 that the whole code base shares, in SI units.

Every number cites its source: "Table N" and "section N" refer to
Volpe, Balaram, Ohm & Ivlev, "Rocky 7: a next generation Mars rover
prototype", Advanced Robotics 11(4), 1997 (``../shared/reference``).
Values that the paper does not give are the project's choices and say so.
"""

from __future__ import annotations

import math

# --- Vehicle (Table 1, section 2) -------------------------------------------
VEHICLE_LENGTH = 0.61  # [m] Table 1, dimensions 61 x 49 x 31 cm (along x of the rover frame)
VEHICLE_WIDTH = 0.49  # [m] Table 1
VEHICLE_HEIGHT = 0.31  # [m] Table 1
CHASSIS_LENGTH = 0.41  # [m] Table 1, chassis volume 41 x 27 x 15 cm
CHASSIS_WIDTH = 0.27  # [m] Table 1
CHASSIS_HEIGHT = 0.15  # [m] Table 1
WHEEL_DIAMETER = 0.13  # [m] Table 1
GROUND_CLEARANCE = 0.16  # [m] Table 1
ARM_REACH = 0.33  # [m] Table 1
MASS = 11.5  # [kg] Table 1
MAX_SPEED = 0.30  # [m/s] Table 1, 30 cm/s
STEP_CLIMB = 1.5 * WHEEL_DIAMETER  # [m] section 2: "approximately 1.5 wheel diameters"
MAX_DIG_DEPTH = 0.10  # [m] section 2 and section 5: "reach down to 10 cm below the surface"
SEISMOMETER_DIAMETER = 0.05  # [m] section 5: 5 cm cylindrical vessels

# --- Power (Table 1) -----------------------------------------------------------
POWER_COMPUTER = 28.0  # [W] Table 1
POWER_SENSORS = 6.0  # [W] Table 1
POWER_MOTORS_NOMINAL = 8.0  # [W] Table 1
POWER_CONDITIONING = 6.0  # [W] Table 1
POWER_TOTAL = 48.0  # [W] Table 1

# --- Sensors (Table 3) ----------------------------------------------------------
CAMERA_COUNT = 4  # Table 3
CAMERA_FOV = math.radians(120.0)  # [rad] Table 3, 120 deg field of view
STEREO_BASELINE = 0.05  # [m] section 4.4, 5 cm baselines at both ends
ACCEL_RANGE = 2.0 * 9.80665  # [m/s^2] Table 3, +-2 g
GYRO_RANGE = math.radians(100.0)  # [rad/s] Table 3, +-100 deg/s
SPECTROMETER_MIN_WAVELENGTH = 360e-9  # [m] Table 3, 360-850 nm
SPECTROMETER_MAX_WAVELENGTH = 850e-9  # [m] Table 3
LASER_WAVELENGTH = 680e-9  # [m] Table 3

# --- Navigation (Table 5, Fig. 6) -------------------------------------------------
NOMINAL_TRANSLATION = 0.25  # [m] Table 5
NOMINAL_ROTATION = 0.5  # [rad] Table 5
ORIENTATION_ERROR_SMALL = 0.2  # [rad] Table 5, small <= 0.2 rad
ORIENTATION_ERROR_MEDIUM = 1.0  # [rad] Table 5, medium <= 1.0 rad < large
POSITION_ERROR_SMALL = 0.25  # [m] Table 5, small <= 0.25 m
POSITION_ERROR_MEDIUM = 1.5  # [m] Table 5, medium <= 1.5 m < large
OBSTACLE_CENTRE_RANGE = 0.50  # [m] section 4.3/4.4: centre region is the vehicle width out to 50 cm

# --- Localization (section 4.3 step 1) ------------------------------------------------
LANDER_FIX_RANGE = 10.0  # [m] project choice: beyond it the lander's cameras cannot find the rover's cylinder

# --- Test area (section 6) ---------------------------------------------------------
MARSYARD_WIDTH = 15.0  # [m] section 6, 15 x 25 m (x, east)
MARSYARD_LENGTH = 25.0  # [m] section 6 (y, north)
ROCK_SIZE_BINS = (0.0, 0.075, 0.15, 0.30, 0.60)  # [m] section 6, Fig. 12 bins 0-7.5, 7.5-15, 15-30, 30-60 cm

# --- Mars ---------------------------------------------------------------------------
MARS_GRAVITY = 3.71  # [m/s^2] standard value (not in the paper)
