"""Individual time steps (integrators/leapfrog_bins.py) against global steps on the same problems.

Sedov (a hot centre in cold gas: the case the limiter exists for) and Sod: the same errors
within 10% as global steps, with fewer particle updates for Sedov; the limiter keeps every
particle within 2 bins of its neighbours and wakes inactive particles as the shock reaches them;
the choice is checked before anything compiles. (Resume across bins: tests/test_checkpoint.py.)
"""
import numpy as np
import pytest

import taichi_sph as ts


def _run(scene, timestep, **kw):
    sim = ts.Simulation.from_scene(scene, progress=False, timestep=timestep, **kw)
    return sim, sim.run()


def _run_stirred(scene, **kw):
    """``scene`` with individual steps and random velocities added (so nothing cancels by symmetry)."""
    sim = ts.Simulation.from_scene(scene, progress=False, timestep="individual", **kw)
    arrays = sim.particles()
    v = arrays["v"]
    arrays["v"] = v + 0.3 * (np.abs(v).max() + 0.1) * np.random.default_rng(1).normal(size=v.shape)
    sim.reset(arrays)
    return sim, sim.run()


def test_pair_kicks_conserve_momentum_to_round_off():
    """Hydro pairs are accounted as pairs: momentum is exact with the bins spread (per-particle kicks: 2.5e-2)."""
    sim, summary = _run_stirred("sedov", n=10, t_end=0.02)
    assert len(summary["counters"]["updates_per_bin"]) >= 3
    assert summary["conservation"]["momentum"] < 1e-12  # measured 2.6e-14
    assert summary["conservation"]["energy"] < 1e-3  # measured 2.4e-4 (the per-particle scheme: 1.1e-3)


def test_far_gravity_on_the_block_and_shifted_pairs_conserve_momentum_and_angular_momentum():
    """Near gravity is accounted by pairs, far gravity kicked on the block (every particle at once), the pair
    terms turned along the shifted separation: on the stirred Evrard collapse with gravity in f64 momentum
    measured 2.0e-14 and angular momentum 5.6e-16 (pair terms along x_i - x_j: 7.5e-8; far gravity kicked
    per particle: 3.0e-5 and 4.0e-7 in mixed precision; per-particle kicks of everything: 2.1e-4, 1.3e-5)."""
    sim, summary = _run_stirred("evrard", n=12, t_end=0.3, gravity_precision="f64")
    assert len(summary["counters"]["updates_per_bin"]) >= 2
    assert summary["conservation"]["momentum"] < 1e-12
    assert summary["conservation"]["angular_momentum"] < 1e-12


@pytest.fixture(scope="module")
def sedov_pair():
    kw = {"n": 14, "t_end": 0.05}
    return _run("sedov", "global", **kw), _run("sedov", "individual", **kw)


def test_sedov_same_errors_fewer_updates(sedov_pair):
    (_, glob), (sim, ind) = sedov_pair
    for key in ("shock_radius_rel_error", "peak_density_ratio", "L1_density"):
        assert ind["error"][key] == pytest.approx(glob["error"][key], rel=0.10), key
    c = ind["counters"]
    assert c["timestep"] == "individual"
    assert c["particle_updates"] == sum(c["updates_per_bin"].values())
    # measured (n = 14): 0.14 of the all-active updates, 5.2x fewer than the global run's
    assert c["particle_updates"] < 0.3 * glob["steps"] * glob["n_particles"]
    assert len(c["updates_per_bin"]) >= 4  # the bins really spread
    # energy: measured 1.7e-4 (global 5.2e-4; per-particle kicks 6.3e-4)
    assert ind["conservation"]["energy"] < 6e-4


def _check_limiter(sim, limit_bins):
    """After a block start no particle's bin is more than ``limit_bins`` coarser than a neighbour's own."""
    integ = sim.integrator
    integ.start()
    integ._start_block(np.inf, relist=True)
    p = sim.system.p
    bins, own, x, h = p.get("time_bin"), p.get("bin_new"), p.get("x"), p.get("h")
    support = sim.system.hydro.support
    assert own.max() - own.min() >= 3  # the hot centre's own limits are several bins finer than the cold gas
    from scipy.spatial import cKDTree

    pairs = cKDTree(x).query_pairs(support * h.max())
    for i, j in pairs:
        r = np.linalg.norm(x[i] - x[j])
        if r < support * max(h[i], h[j]):
            assert bins[i] >= own[j] - limit_bins and bins[j] >= own[i] - limit_bins, (i, j, bins[i], own[j])


def test_limiter_bounds_neighbour_bins_and_wakes_particles(sedov_pair):
    (_, _), (sim, _) = sedov_pair
    assert sim.integrator.woken > 0  # cold particles in coarse bins were woken as the blast reached them
    _check_limiter(sim, 2)  # the default factor 4


def test_limiter_factor_is_a_parameter():
    """timestep_limiter=1: no particle steps longer than any neighbour's own step allows."""
    sim, summary = _run("sedov", "individual", n=10, t_end=0.01, timestep_limiter=1)
    assert summary["status"] == "completed" and sim.integrator.limiter_bins == 0
    _check_limiter(sim, 0)


def test_sod_same_errors_as_global_steps():
    (_, glob), (_, ind) = _run("sod", "global", n=200), _run("sod", "individual", n=200)
    for key in ("L1_density", "L1_velocity", "L1_pressure"):
        assert ind["error"][key] == pytest.approx(glob["error"][key], rel=0.10), key
    assert ind["conservation"]["energy"] < 1e-4  # measured 1e-5 at n = 400 (global 4e-6)


@pytest.mark.parametrize("over,message", [({"integrator": "rkf45"}, "needs integrator=leapfrog"),
                                          ({"timestep": "bins"}, "timestep"),
                                          ({"timestep_limiter": "3"}, "timestep_limiter")])
def test_timestep_choice_is_checked(over, message):
    with pytest.raises((ValueError, ts.ParameterError), match=message):
        ts.Simulation.from_scene("sod", progress=False, **{"timestep": "individual", **over})
