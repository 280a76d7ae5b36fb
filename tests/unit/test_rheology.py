"""Viscosity models of METHOD.md section 5 against their formulas (gamma_dot = 2 ||E||)."""

import math

import numpy as np
import pytest

from wcmps import rheology

GRAINS = dict(mu0=0.5, power_index=0.4, m=50.0, friction_angle=0.35, cohesion=0.0,
              yield_criterion="mohr_coulomb", mu_max=1e4)


def viscosity(model, strain_rate, pressure, **changes):
    parameters = dict(GRAINS, **changes)
    if model == "bingham_biviscous":
        parameters.pop("m")
    out = np.zeros(len(strain_rate))
    rheology.MODELS[model].bind(parameters)(np.asarray(strain_rate, float), np.asarray(pressure, float), out)
    return out


def test_herschel_bulkley_exp_is_eq13():
    strain = np.array([0.05, 0.5, 5.0])  # ||E||, 1/s
    p = np.array([200.0, 1000.0, 3000.0])
    rate = 2 * strain
    tau_y = p * math.sin(0.35)
    expected = tau_y * (1 - np.exp(-50.0 * rate)) / rate + 0.5 * rate ** (0.4 - 1)
    assert np.allclose(viscosity("herschel_bulkley_exp", strain, p), expected, rtol=1e-12)


def test_herschel_bulkley_exp_limits_and_cap():
    # as ||E|| -> 0 the plastic term tends to m tau_y; the power term diverges for N < 1 -> cap
    out = viscosity("herschel_bulkley_exp", [0.0, 1e-9], [100.0, 100.0], power_index=1.0, mu_max=1e12)
    assert out == pytest.approx([50.0 * 100 * math.sin(0.35) + 0.5] * 2, rel=1e-6)
    assert np.all(viscosity("herschel_bulkley_exp", [0.0, 1e-9], [100.0, 100.0]) == 1e4)
    # no pressure, no cohesion: no yield stress, the power law alone
    assert viscosity("herschel_bulkley_exp", [0.5], [0.0]) == pytest.approx(0.5)


def test_simple_shear_stress_is_textbook_herschel_bulkley():
    # tau = mu gamma_dot -> tau_y + K gamma_dot^N once m gamma_dot >> 1
    gamma_dot = 4.0
    tau = viscosity("herschel_bulkley_exp", [gamma_dot / 2], [1000.0])[0] * gamma_dot
    assert tau == pytest.approx(1000 * math.sin(0.35) + 0.5 * gamma_dot**0.4, rel=1e-12)


def test_drucker_prager_plane_strain_match():
    phi, c, p = 0.35, 200.0, 1000.0
    out = viscosity("herschel_bulkley_exp", [10.0], [p], yield_criterion="drucker_prager_plane_strain",
                    cohesion=c, mu0=0.0)
    t = math.tan(phi)
    tau_y = 3 * (c + p * t) / math.sqrt(9 + 12 * t * t)
    assert out[0] * 20.0 == pytest.approx(tau_y * (1 - math.exp(-50 * 20.0)), rel=1e-12)
    # close to, but below, the Mohr-Coulomb value for this angle
    assert 0.9 < tau_y / (c * math.cos(phi) + p * math.sin(phi)) < 1.0


def test_bingham_biviscous_is_eq12():
    tau_y = 1000 * math.sin(0.35)
    slow, fast = 1e-3, 10.0  # ||E||; mu_max * 2e-3 = 20 Pa < tau_y: unyielded
    out = viscosity("bingham_biviscous", [slow, fast], [1000.0, 1000.0])
    assert out[0] == 1e4
    assert out[1] == pytest.approx(tau_y / 20.0 + 0.5 * 20.0 ** (0.4 - 1), rel=1e-12)


def test_models_are_registered_with_schemas():
    assert set(rheology.MODELS) == {"newtonian", "herschel_bulkley_exp", "bingham_biviscous", "mu_i"}
    assert "m" in rheology.MODELS["herschel_bulkley_exp"].schema
    assert "m" not in rheology.MODELS["bingham_biviscous"].schema


# ---------------------------------------------------------------- mu(I)

MU_I = dict(friction_angle=0.35, friction_angle_2=math.radians(32.76), i0=0.279, grain_diameter=0.002,
            solid_density=2500.0, mu_max=1e6)


def mu_i_viscosity(strain_rate, pressure, **changes):
    out = np.zeros(len(strain_rate))
    rheology.MODELS["mu_i"].bind(dict(MU_I, **changes))(np.asarray(strain_rate, float),
                                                        np.asarray(pressure, float), out)
    return out


def test_mu_i_is_jop_forterre_pouliquen():
    # ||tau|| = mu_eff gamma_dot = mu(I) p with I = gamma_dot d / sqrt(p / rho_s) (Jop et al. 2006, Eqs. 1-2)
    strain = np.array([0.5, 5.0, 50.0])  # ||E||, 1/s
    p = np.array([100.0, 1000.0, 300.0])
    rate = 2 * strain
    inertial = rate * 0.002 / np.sqrt(p / 2500.0)
    mu_s, mu_2 = math.tan(0.35), math.tan(math.radians(32.76))
    expected = (mu_s + (mu_2 - mu_s) / (0.279 / inertial + 1)) * p / rate
    assert np.allclose(mu_i_viscosity(strain, p), expected, rtol=1e-12)


def test_mu_i_limits():
    mu_s, mu_2 = math.tan(0.35), math.tan(math.radians(32.76))
    p = 500.0
    # quasi-static limit I -> 0: the stress ratio tends to mu_s (the Coulomb yield tau = p tan(phi))
    slow = 1e-6
    assert mu_i_viscosity([slow / 2], [p], mu_max=1e12)[0] * slow / p == pytest.approx(mu_s, rel=1e-6)
    # rapid limit I -> infinity: it saturates at mu_2
    fast = 1e7
    assert mu_i_viscosity([fast / 2], [p])[0] * fast / p == pytest.approx(mu_2, rel=1e-4)
    # I = I0: halfway between mu_s and mu_2
    rate = 0.279 * math.sqrt(p / 2500.0) / 0.002
    assert mu_i_viscosity([rate / 2], [p])[0] * rate / p == pytest.approx(0.5 * (mu_s + mu_2), rel=1e-12)
    # regularisation: at rest (or slower than mu_s p / mu_max) the cap; no pressure, no friction
    assert mu_i_viscosity([0.0, 1e-9], [p, p]).tolist() == [1e6, 1e6]
    assert mu_i_viscosity([1.0], [0.0])[0] == 0.0


def test_mu_i_schema_checks_its_keys():
    from wcmps import scene as scene_module
    from wcmps.errors import SceneError
    base = """
[scene]
name = "t"
[geometry]
width = 0.05
height = 0.05
[[block]]
x = [0.0, 0.05]
y = [0.0, 0.02]
[material]
density = 950.0
rheology = "mu_i"
friction_angle = 0.35
mu_max = 1e4
{extra}
[numerics]
l0 = 0.005
end_time = 0.1
output_interval = 0.1
"""
    parameters = scene_module.loads(base.format(extra="")).material.parameters
    assert parameters["i0"] == 0.279 and parameters["grain_diameter"] == 0.002
    assert parameters["solid_density"] == 2500.0
    with pytest.raises(SceneError, match="m is not a key of rheology 'mu_i'"):
        scene_module.loads(base.format(extra="m = 50.0"))
    with pytest.raises(SceneError, match="friction_angle_2"):
        scene_module.loads(base.format(extra="friction_angle_2 = 0.3"))
