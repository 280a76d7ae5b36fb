"""The analytic steady incline flow of validation/bagnold.py against the solver's own mu(I)
(wcmps.rheology.friction_coefficient): the profile must be the one the law gives at every depth."""

import math

import numpy as np
import pytest

from validation import bagnold
from wcmps.rheology import friction_coefficient

M = bagnold.MATERIAL


@pytest.mark.parametrize("theta_deg", [21.0, 25.0, 30.0])
def test_the_bagnold_profile_is_the_mu_i_law_at_every_depth(theta_deg):
    theta, depth = math.radians(theta_deg), 0.04
    z = np.linspace(0.002, 0.038, 10)
    h = 1e-7
    rate = (bagnold.bagnold_profile(z + h, depth, theta) - bagnold.bagnold_profile(z - h, depth, theta)) / (2 * h)
    pressure = M["density"] * bagnold.G * math.cos(theta) * (depth - z)  # lithostatic
    inertial = rate * M["grain_diameter"] / np.sqrt(pressure / M["solid_density"])
    mu = [friction_coefficient(i, math.tan(M["friction_angle"]), math.tan(M["friction_angle_2"]), M["i0"])
          for i in inertial]
    # shear over normal stress is tan(theta) on every plane of a steady infinite layer
    assert np.allclose(mu, math.tan(theta), rtol=1e-6)


def test_the_flow_rule_is_the_depth_average_of_the_profile():
    theta, depth = math.radians(25.0), 0.04
    z = np.linspace(0.0, depth, 20001)
    mean = np.trapezoid(bagnold.bagnold_profile(z, depth, theta), z) / depth
    assert bagnold.flow_rule_speed(depth, theta) == pytest.approx(mean, rel=1e-6)


def test_no_steady_flow_outside_the_two_friction_angles():
    with pytest.raises(ValueError, match="steady flow needs"):
        bagnold.inertial_number(math.radians(15.0))
