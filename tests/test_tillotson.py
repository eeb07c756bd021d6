"""Tillotson EOS (taichi_sph.eos.tillotson): reference state, regime continuity,
thermodynamic sound speed, low-density options, cold curve / temperature, host API.

The host ``evaluate`` runs the simulation's ti.func through one Taichi kernel, with the
SI <-> PLANETARY unit conversion, so these tests also cover ``bind``.
"""

import numpy as np
import pytest

from taichi_sph import backend
from taichi_sph.eos import (IdealGas, Tillotson, cold_energy, energy_from_temperature,
                            evaluate, material, names, temperature)
from taichi_sph.eos.materials import BY_ID, material_ids
from taichi_sph.units import UnitSystem

f64_only = pytest.mark.skipif(backend.current().precision != "f64",
                              reason="1e-6-level checks need the f64 backend")

#: Relative tolerance of exact-in-principle identities: f64 round-off, or f32's ~1e-7.
TIGHT = 1e-9 if backend.current().precision == "f64" else 5e-6
MATS = names("Tillotson")
# Materials for the derivative checks: both A = B and A != B, alpha = beta and alpha != beta.
DERIV_MATS = ("granite", "iron", "basalt", "dunite", "ice", "water", "iron_benz")


# ----------------------------------------------------------- independent reference (numpy)
def ref_parts(m, rho, u):
    """docs/physics.md section 6 / Melosh (1989) P_c, P_e and the closed-form c_c^2, c_e^2."""
    eta = rho / m.rho0
    mu = eta - 1.0
    nu = 1.0 / eta - 1.0
    om = u / (m.E0 * eta**2) + 1.0
    Pc = (m.a + m.b / om) * rho * u + m.A * mu + m.B * mu**2
    ea = np.exp(-m.alpha * nu**2)
    eb = np.exp(-m.beta * nu)
    Pe = m.a * rho * u + (m.b * rho * u / om + m.A * mu * eb) * ea
    cc2 = ((Pc / rho) * (1 + m.a + m.b / om) + m.b * (om - 1) / om**2 * (2 * u - Pc / rho)
           + (m.A + m.B * (eta**2 - 1)) / rho)
    ce2 = ((Pe / rho) * (1 + m.a + (m.b / om) * ea)
           + ((m.b * rho * u / (om**2 * eta**2)) * ((2 * u - Pe / rho) / (m.E0 * rho)
                                                     + 2 * m.alpha * nu * om / m.rho0)
              + (m.A / m.rho0) * (1 + (mu / eta**2) * (m.beta + 2 * m.alpha * nu - eta)) * eb)
           * ea)
    return Pc, Pe, cc2, ce2


def regime(m, rho, u):
    """0 compressed/cold, 1 hybrid, 2 hot expanded (docs/physics.md section 6)."""
    hot = (rho < m.rho0) & (u > m.E_cv)
    hyb = (rho < m.rho0) & (u >= m.E_iv) & (u <= m.E_cv)
    return np.where(hot, 2, np.where(hyb, 1, 0))


def state_grid(m, n=40):
    eta = np.concatenate([np.linspace(0.3, 0.98, n), np.linspace(1.02, 3.0, n)])
    u = np.geomspace(1e-3 * m.E_iv, 20 * m.E_cv, n)
    E, U = np.meshgrid(eta, u)
    return (E * m.rho0).ravel(), U.ravel()


def numerical_c2(m, rho, u, rel=1e-5, **kw):
    """(dP/drho)_u + (P/rho^2)(dP/du)_rho from 4th-order central differences of the
    host evaluate: f' = [8 (f(+h) - f(-h)) - (f(+2h) - f(-2h))] / (12 h)."""

    def deriv(fn, h):
        return (8 * (fn(h) - fn(-h)) - (fn(2 * h) - fn(-2 * h))) / (12 * h)

    P, _ = evaluate(m, rho, u, **kw)
    dPdrho = deriv(lambda d: evaluate(m, rho + d, u, **kw)[0], rel * rho)
    dPdu = deriv(lambda d: evaluate(m, rho, u + d, **kw)[0], rel * u)
    return dPdrho + P / rho**2 * dPdu


def away_from_edges(m, rho, u, rel=2e-5):
    """Points whose difference stencil stays inside one regime."""
    r = regime(m, rho, u)
    ok = np.ones_like(rho, dtype=bool)
    for fr, fu in [(1 + rel, 1), (1 - rel, 1), (1, 1 + rel), (1, 1 - rel)]:
        ok &= regime(m, rho * fr, u * fu) == r
    return ok & (np.abs(rho / m.rho0 - 1) > 10 * rel)


# ------------------------------------------------------------------------------- tests
def test_material_table_and_lookup():
    assert material(100).name == "iron" and material(101).name == "granite"
    assert material(102).name == "water" and material(103).name == "basalt"
    assert material("Til_granite").mat_id == 101 and material("OLIVINE").name == "dunite"
    assert material("granite_benz").rho0 == 2700.0 and material("iron_benz").E_iv == 1.42e6
    assert len(set(m.mat_id for m in BY_ID.values())) == len(BY_ID) and len(MATS) == 8
    # SWIFT's Tillotson ids exactly (104 is Til_ice); the sets SWIFT lacks in the private 9xx range;
    # the SESAME and ANEOS tables under SWIFT's ids and names
    assert material(104).name == "ice" and material("Til_ice").mat_id == 104
    assert set(material_ids("Tillotson")) == {100, 101, 102, 103, 104, 900, 901, 902}
    assert set(BY_ID) == {100, 101, 102, 103, 104, 900, 901, 902, 300, 301, 302, 400, 401, 402}
    assert material("forsterite").mat_id == 400 and material("ANEOS_fe85si15").mat_id == 402
    assert material(300).name == "SESAME_iron" and material("iron").mat_id == 100
    for bad in ("granit", 99, 1000, None, 3.5, True, 403, 200):
        with pytest.raises(ValueError, match="allowed materials are .*granite \\(101\\)"):
            material(bad)


def test_registry_names_swift_ids_of_other_families():
    """An id of a family not implemented (HM80, AQUA) is named (not run or drawn as another material);
    colours and iron by family; the SESAME and ANEOS tables run."""
    from taichi_sph.eos.materials import check_implemented, colour_family, describe_id, iron_ids

    assert describe_id(400) == "ANEOS forsterite (400)" and describe_id(301) == "SESAME basalt (301)"
    assert describe_id(101) == "Tillotson granite (101)" and describe_id(7) == "unknown id 7"
    assert colour_family(400) == "rock" and colour_family(104) == "water" and colour_family(7) is None
    assert set(iron_ids()) >= {100, 300, 401, 402, 901} and 101 not in iron_ids()
    assert describe_id(201) == "HM80 ice (201)"
    with pytest.raises(ValueError, match="HM80 ice \\(201\\)"):
        check_implemented([101, 201], "ic.hdf5")
    check_implemented([100, 101, 104, 300, 400, 402], "ic.hdf5")


def test_constructor_validation():
    with pytest.raises(ValueError, match="low_density"):
        Tillotson(["iron"], low_density="clip")
    with pytest.raises(ValueError, match="hybrid_soundspeed"):
        Tillotson(["iron"], hybrid_soundspeed="linear")
    with pytest.raises(ValueError, match="eta_cut"):
        Tillotson(["iron"], low_density="cut", eta_cut=1.2)
    with pytest.raises(ValueError, match="allowed materials"):
        Tillotson(["iron", "granit"])
    eos = Tillotson(["granite", 100, "Til_iron"])
    assert eos.material_ids == (101, 100) and eos.name == "tillotson"
    with pytest.raises(ValueError, match="rho"):
        evaluate("iron", [-1.0], [0.0])
    assert IdealGas().material_ids == (0,)


@f64_only
@pytest.mark.parametrize("name", MATS)
def test_reference_state(name):
    m = material(name)
    P, c = evaluate(m, [m.rho0], [0.0])
    assert abs(P[0]) <= 1e-9 * m.A
    assert c[0] == pytest.approx(np.sqrt(m.A / m.rho0), rel=1e-12)


def test_granite_reference_sound_speed():
    _, c = evaluate("granite", [2680.0], [0.0])
    assert c[0] == pytest.approx(2591.6, abs=0.05)  # docs/physics.md section 6


@f64_only
@pytest.mark.parametrize("hybrid", ["interpolate", "exact"])
def test_matches_independent_formulas(hybrid):
    """P in all regimes and c^2 in the pure regimes equal a numpy re-implementation."""
    for name in DERIV_MATS:
        m = material(name)
        rho, u = state_grid(m)
        P, c = evaluate(m, rho, u, hybrid_soundspeed=hybrid)
        Pc, Pe, cc2, ce2 = ref_parts(m, rho, u)
        r = regime(m, rho, u)
        w = (u - m.E_iv) / (m.E_cv - m.E_iv)
        Pref = np.where(r == 0, Pc, np.where(r == 2, Pe, w * Pe + (1 - w) * Pc))
        np.testing.assert_allclose(P, Pref, rtol=1e-11, atol=1e-11 * m.A)
        c2ref = np.maximum(np.where(r == 0, cc2, ce2), m.A / m.rho0)
        pure = r != 1
        np.testing.assert_allclose(c[pure] ** 2, c2ref[pure], rtol=1e-10)
        if hybrid == "interpolate":
            c2h = np.maximum(w * ce2 + (1 - w) * cc2, m.A / m.rho0)
            np.testing.assert_allclose(c[r == 1] ** 2, c2h[r == 1], rtol=1e-10)


@f64_only
@pytest.mark.parametrize("name", DERIV_MATS)
def test_continuity_at_Eiv_Ecv(name):
    m = material(name)
    rho = m.rho0 * np.array([0.3, 0.6, 0.85, 0.97, 0.999])
    for E in (m.E_iv, m.E_cv):
        lo = np.full_like(rho, E * (1 - 1e-10))
        hi = np.full_like(rho, E * (1 + 1e-10))
        P1, c1 = evaluate(m, rho, lo)
        P2, c2 = evaluate(m, rho, hi)
        np.testing.assert_allclose(P1, P2, rtol=1e-8, atol=1e-8 * m.A)
        np.testing.assert_allclose(c1, c2, rtol=1e-8)


@f64_only
def test_soundspeed_is_thermodynamic_derivative():
    """c^2 = (dP/drho)_u + (P/rho^2)(dP/du)_rho to 1e-6 relative, in each regime, away from
    the floor c^2 = A/rho0.  In the hybrid band this holds for hybrid_soundspeed="exact"
    (the default "interpolate" is docs/physics.md's interpolated c^2; its deviation is printed)."""
    counts = {"compressed": 0, "cold expanded": 0, "hybrid": 0, "hot expanded": 0}
    worst_interp = 0.0
    for name in DERIV_MATS:
        m = material(name)
        rho, u = state_grid(m, 30)
        keep = away_from_edges(m, rho, u)
        rho, u = rho[keep], u[keep]
        r = regime(m, rho, u)
        for hybrid in ("interpolate", "exact"):
            _, c = evaluate(m, rho, u, hybrid_soundspeed=hybrid)
            c2num = numerical_c2(m, rho, u)
            sel = c2num > 1.01 * m.A / m.rho0  # not on the floor
            if hybrid == "interpolate":
                sel_pure = sel & (r != 1)
                np.testing.assert_allclose(c[sel_pure] ** 2, c2num[sel_pure], rtol=1e-6)
                h = sel & (r == 1)
                if h.any():
                    worst_interp = max(worst_interp,
                                       np.max(np.abs(c[h] ** 2 / c2num[h] - 1)))
            else:
                np.testing.assert_allclose(c[sel] ** 2, c2num[sel], rtol=1e-6)
                counts["compressed"] += int(np.sum(sel & (rho > m.rho0)))
                counts["cold expanded"] += int(np.sum(sel & (r == 0) & (rho < m.rho0)))
                counts["hybrid"] += int(np.sum(sel & (r == 1)))
                counts["hot expanded"] += int(np.sum(sel & (r == 2)))
    print(f"checked points per regime: {counts}; interpolated hybrid c^2 deviates from "
          f"the thermodynamic value by up to {worst_interp:.2g} (relative)")
    assert all(v >= 20 for v in counts.values()), counts


def test_low_density_tension():
    for name in MATS:
        m = material(name)
        rho = m.rho0 * np.array([0.97, 0.9, 0.6])
        P, c = evaluate(m, rho, np.zeros(3), low_density="tension")
        mu = rho / m.rho0 - 1
        np.testing.assert_allclose(P, m.A * mu + m.B * mu**2, rtol=TIGHT)
        # Tension wherever A mu + B mu^2 < 0, i.e. 1 - A/B < eta < 1 (all eta < 1 if A >= B).
        tense = m.A * mu + m.B * mu**2 < 0
        assert tense[0] and tense[1] and np.all(P[tense] < 0)
        assert np.all(c >= np.sqrt(m.A / m.rho0) * (1 - TIGHT))


def test_low_density_floor():
    for name in MATS:
        m = material(name)
        rho, u = state_grid(m, 25)
        P, c = evaluate(m, rho, u, low_density="floor")
        assert np.all(P >= 0.01 * (1 - TIGHT))
        Pt, ct = evaluate(m, rho, u, low_density="tension")
        clipped = Pt < 0.01
        assert clipped.any()
        np.testing.assert_allclose(P[clipped], 0.01, rtol=TIGHT)
        np.testing.assert_allclose(c[clipped], np.sqrt(m.A / m.rho0), rtol=TIGHT)
        np.testing.assert_array_equal(P[~clipped], Pt[~clipped])
        np.testing.assert_array_equal(c[~clipped], ct[~clipped])


def test_low_density_cut():
    for name in MATS:
        m = material(name)
        # Cold expanded below the cut: P_c = 0 exactly.
        rho = m.rho0 * np.array([0.3, 0.6, 0.79])
        P, c = evaluate(m, rho, np.full(3, 0.5 * m.E_iv), low_density="cut")
        np.testing.assert_array_equal(P, 0.0)
        np.testing.assert_allclose(c, np.sqrt(m.A / m.rho0), rtol=TIGHT)
        # Between the cut and rho0: tension survives.
        P, _ = evaluate(m, m.rho0 * np.array([0.9, 0.97]), np.zeros(2), low_density="cut")
        assert np.all(P < 0)
        # Hybrid below the cut: interpolation between P_e and 0.
        rho = np.array([0.5 * m.rho0])
        u = np.array([0.5 * (m.E_iv + m.E_cv)])
        Pcut, _ = evaluate(m, rho, u, low_density="cut")
        _, Pe, _, _ = ref_parts(m, rho, u)
        np.testing.assert_allclose(Pcut, 0.5 * Pe, rtol=TIGHT)
        # Compressed state (P > 0) is the same in every option.
        rho = m.rho0 * np.array([1.0, 1.3, 2.5])
        u = np.array([0.1 * m.E_iv, m.E_iv, 3 * m.E_cv])
        for opt in ("floor", "cut"):
            np.testing.assert_array_equal(evaluate(m, rho, u, low_density=opt)[0],
                                          evaluate(m, rho, u)[0])
    with pytest.raises(ValueError, match="low_density"):
        evaluate("iron", [7800.0], [0.0], low_density="none")


@f64_only
@pytest.mark.parametrize("name", ["iron", "granite", "ice", "dunite"])
def test_cold_curve_and_temperature(name):
    m = material(name)
    # Below rho0 the cold energy is 0 (cold curve integrand max(P, 0)).
    np.testing.assert_array_equal(cold_energy(m, m.rho0 * np.array([0.2, 0.7, 1.0])), 0.0)
    # Above rho0 it matches an independent RK4 integration of du/drho = P(rho, u)/rho^2
    # with P from the ti.func itself (400 steps of 0.005 rho0; error < 1e-7).
    grid = m.rho0 * np.linspace(1.0, 3.0, 401)

    def f(r, uu):
        return evaluate(m, [r], [uu])[0][0] / r**2

    u_ref = np.zeros_like(grid)
    for k in range(400):
        r0, h, y = grid[k], grid[k + 1] - grid[k], u_ref[k]
        k1 = f(r0, y)
        k2 = f(r0 + h / 2, y + h / 2 * k1)
        k3 = f(r0 + h / 2, y + h / 2 * k2)
        k4 = f(r0 + h, y + h * k3)
        u_ref[k + 1] = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    uc = cold_energy(m, grid)
    np.testing.assert_allclose(uc[1:], u_ref[1:], rtol=1e-5)
    assert np.all(np.diff(uc) > 0)
    # T round trip and clipping.
    T = np.array([10.0, 300.0, 2000.0, 1e4])
    for r in (0.8 * m.rho0, 1.6 * m.rho0):
        u = energy_from_temperature(m, np.full(4, r), T)
        np.testing.assert_allclose(temperature(m, np.full(4, r), u), T, rtol=1e-9)
    assert temperature(m, [2 * m.rho0], [0.0])[0] == 0.0
    assert temperature(m, [m.rho0], [m.C_V * 1000.0])[0] == pytest.approx(1000.0, rel=1e-12)


@f64_only
def test_bind_other_units_and_unknown_id():
    """A run's own Tillotson object in different internal units gives the same SI
    answers; an id it does not hold gives NaN."""
    eos = Tillotson(["iron", "granite"], low_density="tension")
    eos.bind(UnitSystem("test", 1.0e3, 1.0e20, 10.0))
    for name in ("iron", "granite"):
        m = material(name)
        rho, u = state_grid(m, 12)
        out = eos.evaluate_si(m.mat_id, rho, u)
        P, c = evaluate(m, rho, u)
        np.testing.assert_allclose(out["P"], P, rtol=1e-10, atol=1e-10 * m.A)
        np.testing.assert_allclose(out["c"], c, rtol=1e-10)
        np.testing.assert_allclose(out["T"], temperature(m, rho, u), rtol=1e-8, atol=1e-8)
    out = eos.evaluate_si(102, [1000.0], [1e5])
    assert np.isnan(out["P"][0]) and np.isnan(out["c"][0]) and np.isnan(out["T"][0])


def test_negative_u_is_zero():
    P0, c0 = evaluate("granite", [2000.0, 3000.0], [0.0, 0.0])
    P1, c1 = evaluate("granite", [2000.0, 3000.0], [-1e6, -1e6])
    np.testing.assert_array_equal(P0, P1)
    np.testing.assert_array_equal(c0, c1)


def test_plot_tool(tmp_path, load_tool):
    out = load_tool("plot_eos").plot_eos("iron", tmp_path / "iron.png", n=60)
    assert out.exists() and out.stat().st_size > 10_000
