"""The seed's numerics as a preset of the impact scenes (numerics=seed), and the kernels' eta bound.

numerics=seed (Benz 1986): exponential kernel, smoothing lengths fixed at the settled bodies'
(scaled to the exponential kernel of the same width), Monaghan-Gingold viscosity without the
Balsara switch, the rkf12/pc integrator. The grad-h equation has no root below a kernel's
minimum eta (the self term alone exceeds the density): such a run is refused up front.
"""
import numpy as np
import pytest

import taichi_sph as ts
from taichi_sph.kernels import make_kernel
from taichi_sph.params import ParameterError
from taichi_sph.scene import load_scene


def test_seed_numerics_preset_runs_with_fixed_h():
    sim = ts.Simulation.from_scene("benz1986", progress=False, n=400, t_end=0.2, numerics="seed")
    ph = sim.system.physics
    assert (ph.kernel, ph.fixed_h, ph.integrator, ph.viscosity.balsara) == ("exponential", True, "auto", False)
    assert ph.courant_form == "monaghan"  # the impact scenes' default is SWIFT's signal-velocity form
    h0 = sim.particles()["h"].copy()
    s = sim.run()
    assert s["status"] == "completed" and s["steps"] > 10
    assert np.array_equal(sim.particles()["h"], h0)  # never iterated nor drifted
    assert s["conservation"]["energy"] < 1e-4  # measured 8e-6 at N = 600 to 1 h
    assert 60 < s["smoothing"]["mean_neighbours"] < 200  # ~100: the M4 width at eta 0.3
    # the summary records what ran where the preset overrode the recorded parameters
    assert s["setup"]["numerics_seed"]["courant_form"] == "monaghan"
    assert s["setup"]["numerics_seed"]["kernel"] == "exponential" and s["setup"]["numerics_seed"]["fixed_h"]


def test_seed_numerics_refuses_individual_steps():
    """Refused when the parameters are resolved, before a body is settled."""
    with pytest.raises(ParameterError, match="numerics=seed"):
        load_scene("benz1986").resolve({"n": "400", "numerics": "seed", "timestep": "individual"})


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_min_eta_is_where_the_self_term_fills_the_density(dim):
    k = make_kernel("exponential", dim)
    assert k.min_eta() ** dim == pytest.approx(k.norm)  # sigma_d f(0), f(0) = 1
    assert make_kernel("cubic_spline", 3).min_eta() == pytest.approx((1 / np.pi) ** (1 / 3))


def test_eta_below_the_bound_is_refused_before_running():
    from taichi_sph.eos import IdealGas
    from taichi_sph.system import System
    from taichi_sph.units import DIMENSIONLESS

    with pytest.raises(ValueError, match="no root for eta"):
        System(ts.Physics(eos=IdealGas(5 / 3), kernel="exponential", eta=0.3), 10, DIMENSIONLESS)
    System(ts.Physics(eos=IdealGas(5 / 3), kernel="exponential", eta=0.3, fixed_h=True), 10, DIMENSIONLESS)
