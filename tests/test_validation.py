"""Tests of the validation suite (validation/): its model, references, FiPy solve, runner.

The FiPy tests are marked ``fipy`` and skipped without FiPy. ``test_quick_suite`` runs
the whole ``--quick`` suite (about a minute) and checks the report it writes.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from granlog_validation.continuum import monotonicity, refine_initial, richardson
from granlog_validation.knight import fit_knight_curve, knight
from granlog_validation.meanfield import (
    block_density_lattice,
    bulk_from_lattice,
    eq28_density,
    eq30_density,
    eq30_knight,
    meanfield_density,
)
from granlog_validation.model import face_flux, flux_partials, jacobian, observables, rhs
from granlog_validation.reference import solve_map_twin, solve_reference

os.environ.setdefault("FIPY_SOLVERS", "scipy")

RNG = np.random.default_rng(12345)


def _profile(n, empty_top=3, seed=1):
    r = np.random.default_rng(seed).uniform(0.0, 1.0, n)
    r[n - empty_top:] = 0.0
    return r


# ---------------------------------------------------------------- model
@pytest.mark.parametrize("law", ["exponential", "fermi"])
@pytest.mark.parametrize("dz", [1.0, 0.25])
def test_jacobian_matches_central_differences(law, dz):
    r = _profile(14)
    kw = {"gamma": 1.3, "D": 0.7, "law": law, "dz": dz}
    J = jacobian(r, **kw).toarray()
    h = 1e-7
    occupied = np.nonzero(r > 0)[0]
    for j in occupied:
        e = np.zeros_like(r)
        e[j] = h
        col = (rhs(r + e, **kw) - rhs(r - e, **kw)) / (2 * h)
        np.testing.assert_allclose(J[:, j], col, atol=1e-7)


def test_rhs_conserves_mass_and_walls_block_flux():
    r = _profile(20)
    F = face_flux(r, 1.0)
    assert F[0] == 0.0 and F[-1] == 0.0  # rho(0) = 1 and the top wall
    assert abs(rhs(r, gamma=1.0, D=1.0).sum()) < 1e-15
    J = jacobian(r, gamma=1.0, D=1.0)
    np.testing.assert_allclose(np.asarray(J.sum(axis=0)).ravel(), 0.0, atol=1e-15)


def test_flux_guard_gives_zero_not_nan():
    r = np.array([1.0, 0.5, -1e-300, 0.3, 1.0 + 1e-16, 0.2])
    F = face_flux(r, 1.0)
    assert np.all(np.isfinite(F))
    assert F[2] == 0.0  # negative density above
    assert F[5] == 0.0  # 1 - rho_below < 0


def test_flux_is_monotone_in_the_cell_above_only_below_gamma():
    gamma = 0.8
    d = 0.3
    u = np.linspace(0.01, 0.69, 50)
    up = np.array([flux_partials(np.array([d, x]), gamma)[0][1] for x in u])
    alpha = u / (1 - d)
    assert np.all((up < 0) == (alpha > gamma))


def test_observables_of_a_step():
    B = 10
    r = np.zeros(16)
    r[:B] = 1.0
    lat = observables(r)
    assert lat["H"] == B * (B + 1) / 2 and lat["interface"] == B and lat["gap"] == 1.0
    cen = observables(r, convention="centre")
    assert cen["density"] == pytest.approx(1.0)  # H = B^2/2 with cell centres


# ---------------------------------------------------------------- references
def test_reference_radau_and_bdf_agree():
    r0 = np.random.default_rng(0).uniform(0, 1, 12)
    t = np.array([0.0, 1.0, 10.0, 100.0, 1e3])
    a = solve_reference(r0, t, method="Radau")
    b = solve_reference(r0, t, method="BDF")
    assert np.max(np.abs(a.density - b.density)) < 1e-8
    assert a.mass_drift() < 1e-13 and b.mass_drift() < 1e-13


def test_map_twin_is_forward_euler_of_eq9():
    r0 = np.random.default_rng(3).uniform(0, 1, 10)
    tw = solve_map_twin(r0, [0, 1, 2])
    one = r0 + rhs(r0, gamma=1.0, D=1.0)
    np.testing.assert_allclose(tw.rho[1], one, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tw.rho[2], one + rhs(one, gamma=1.0, D=1.0), atol=1e-15)


def test_refined_initial_profile_is_the_same_function():
    r0 = np.array([0.2, 0.9, 0.4])
    f = refine_initial(r0, 0.25)
    assert f.size == 12 and np.all(f[4:8] == 0.9)
    with pytest.raises(ValueError):
        refine_initial(r0, 0.3)


# ---------------------------------------------------------------- mean field, asymptotics
@pytest.mark.parametrize("law", ["exponential", "fermi"])
@pytest.mark.parametrize("k", [1.0, 2.0])
def test_meanfield_closed_form_matches_ode(law, k):
    B, gamma, D, a0 = 20.0, 1.2, 0.9, 0.8
    t = np.array([0.0, 10.0, 1e3, 1e5])

    def m(alpha):
        if law == "exponential":
            return np.exp(-alpha / gamma)
        return 1.0 / (1.0 + np.exp((alpha - 1) / gamma))

    sol = solve_ivp(lambda _, a: k * D / B * a**2 * m(a / (1 - a)), (0, t[-1]), [a0],
                    t_eval=t, method="LSODA", rtol=1e-12, atol=1e-14)
    got = meanfield_density(t, a0, B=B, gamma=gamma, D=D, k=k, law=law)
    np.testing.assert_allclose(got, sol.y[0], rtol=0, atol=1e-8)


def test_eq28_solves_its_equation_and_eq30_is_its_leading_order():
    B, gamma, D, r0 = 30.0, 1.0, 1.0, 0.85
    t = np.geomspace(1.0, 1e12, 12)
    c = D * np.exp(1 / gamma) / B
    d = gamma * (1 - r0) ** 2 * np.exp(1 / (gamma * (1 - r0)))
    eps = 1 - eq28_density(t, r0, B=B, gamma=gamma, D=D)
    np.testing.assert_allclose(gamma * eps**2 * np.exp(1 / (gamma * eps)), c * t + d, rtol=1e-10)
    e30 = eq30_density(t, r0, B=B, gamma=gamma, D=D)
    np.testing.assert_allclose(e30, 1 - 1 / (gamma * np.log(c * t + d)), rtol=1e-14)
    p = eq30_knight(r0, B=B, gamma=gamma, D=D)
    np.testing.assert_allclose(knight(t, **p), e30, rtol=1e-13)


def test_gap_origin_needs_the_gap_to_rise_from_below():
    from granlog_validation.compare import first_time_within, gap_origin

    t = np.arange(6.0)
    assert gap_origin(t, [0.84, 0.3, 0.5, 0.79, 0.81, 0.9]) == 4.0
    assert gap_origin(t, [0.9, 0.85, 0.82, 0.81, 0.8, 0.9]) is None
    assert first_time_within(t, [1, 0, 1, 0, 0, 0], 0.5) == 3.0
    assert first_time_within(t, [0, 0, 0, 0, 0, 1], 0.5) is None


def test_block_density_round_trip():
    a = np.array([0.5, 0.9, 0.99])
    np.testing.assert_allclose(bulk_from_lattice(block_density_lattice(a, 17.0), 17.0), a)
    # a lattice block of integer height b and density a has H = a b (b + 1) / 2
    b, av = 12, 0.75
    r = np.zeros(20)
    r[:b] = av
    assert observables(r)["density"] == pytest.approx(block_density_lattice(av, av * b))


# ---------------------------------------------------------------- fits, Richardson
def test_knight_fit_recovers_known_parameters():
    true = {"rho_inf": 0.98, "delta_rho_inf": 0.15, "G": 0.23, "tau": 800.0}
    t = np.geomspace(1.0, 1e7, 60)
    f = fit_knight_curve(t, knight(t, **true))
    assert f["success"]
    for p, v in true.items():
        assert f["value"][p] == pytest.approx(v, rel=1e-5)


def test_richardson_recovers_order_and_limit():
    h = np.array([1.0, 0.5, 0.25, 0.125])
    q = 2.0 + 0.3 * h**1.5
    r = richardson(q)
    assert r["order"] == pytest.approx(1.5, abs=1e-10)
    assert r["estimate"] == pytest.approx(2.0, abs=1e-12)
    bad = richardson(np.array([1.0, 1.1, 1.05]))
    assert np.isnan(bad["order"]) and not bad["monotone"]


def test_monotonicity_reports_dense_bulk():
    r = np.array([0.95, 0.95, 0.95, 0.02, 0.0])
    m = monotonicity(r, 1.0)
    assert m["fraction"][0] == pytest.approx(2 / 3)  # alpha = 19, 19, 0.4
    assert m["max_alpha_over_gamma"][0] == pytest.approx(0.95 / 0.05)


# ---------------------------------------------------------------- FiPy
fipy_only = pytest.mark.fipy


@fipy_only
def test_fipy_one_step_is_implicit_upwind_euler():
    """One FiPy step with frozen velocities equals a hand-built implicit upwind system."""
    fp = pytest.importorskip("fipy")
    from granlog_validation.fipy_model import LU_TOLERANCE, face_velocity

    n, dz, dt = 7, 0.5, 0.3
    r0 = _profile(n, empty_top=2)
    v = face_velocity(r0, gamma=1.0, D=1.0, law="exponential")
    mesh = fp.Grid1D(nx=n, dx=dz)
    var = fp.CellVariable(mesh=mesh, value=r0.copy(), hasOld=True)
    vel = fp.FaceVariable(mesh=mesh, rank=1, value=v[None, :])
    eq = fp.TransientTerm(var=var) + fp.UpwindConvectionTerm(coeff=vel, var=var) == 0
    var.updateOld()
    eq.solve(var=var, dt=dt, solver=fp.LinearLUSolver(tolerance=LU_TOLERANCE, criterion="RHS"))
    # (rho - rho_old)/dt + (Phi_top - Phi_bottom)/dz = 0, Phi_k = v_k rho_k (cell above)
    A = np.eye(n)
    for k in range(1, n):  # interior face k between cells k-1 (below) and k (above)
        c = dt / dz * v[k]
        A[k - 1, k] += c  # top face of cell k-1
        A[k, k] -= c  # bottom face of cell k
    np.testing.assert_allclose(var.value, np.linalg.solve(A, r0), atol=1e-14)
    assert abs(var.value.sum() - r0.sum()) < 1e-14


@fipy_only
def test_fipy_reused_term_follows_coefficient_changes():
    """usnistgov/fipy#1223: a reused term must see new values, including a sign change."""
    fp = pytest.importorskip("fipy")
    n = 6
    mesh = fp.Grid1D(nx=n, dx=1.0)
    r0 = np.linspace(0.2, 0.7, n)
    results = {}
    for mode in ("reuse", "rebuild"):
        var = fp.CellVariable(mesh=mesh, value=r0.copy(), hasOld=True)
        vel = fp.FaceVariable(mesh=mesh, rank=1, value=0.0)

        def make(var=var, vel=vel):
            return fp.TransientTerm(var=var) + fp.UpwindConvectionTerm(coeff=vel, var=var) == 0

        eq = make()
        out = []
        for v in (-0.5, -1.5, +0.8, -0.2):
            face = np.full(n + 1, v)
            face[[0, -1]] = 0.0
            vel.setValue(face[None, :])
            if mode == "rebuild":
                eq = make()
            var.updateOld()
            eq.sweep(var=var, dt=0.7, solver=fp.LinearLUSolver(tolerance=1e-14,
                                                                 criterion="RHS"))
            out.append(np.array(var.value))
        results[mode] = np.array(out)
    np.testing.assert_allclose(results["reuse"], results["rebuild"], atol=1e-15)
    # the positive velocity takes the cell below as upwind: mass moves up
    assert results["reuse"][2, -1] > results["reuse"][1, -1]


@fipy_only
@pytest.mark.parametrize("law", ["exponential", "fermi"])
def test_fipy_matches_eq9_and_conserves_mass(law):
    pytest.importorskip("fipy")
    from granlog_validation.fipy_model import solve_fipy

    r0 = np.random.default_rng(7).uniform(0, 1, 12)
    t = np.array([0.0, 0.5, 1.0, 2.0])
    f = solve_fipy(r0, t, law=law, tol=1e-6)
    ref = solve_reference(r0, t, law=law)
    assert np.max(np.abs(f.density - ref.density)) < 1e-4
    assert f.mass_drift() < 1e-12
    assert f.info["min_rho"] >= -1e-12 and f.info["max_rho"] <= 1 + 1e-12
    assert f.info["worst_residual"] <= f.info["sweep_tol"]


@fipy_only
def test_fipy_rebuild_and_reuse_give_the_same_solution():
    pytest.importorskip("fipy")
    from granlog_validation.fipy_model import solve_fipy

    r0 = np.random.default_rng(8).uniform(0, 1, 10)
    t = np.array([0.0, 0.5, 1.0])
    a = solve_fipy(r0, t, tol=1e-4, rebuild=False)
    b = solve_fipy(r0, t, tol=1e-4, rebuild=True)
    np.testing.assert_array_equal(a.info["schedule"], b.info["schedule"])
    np.testing.assert_allclose(a.rho, b.rho, atol=1e-14)


@fipy_only
def test_fipy_columns_are_independent():
    """Columns stacked in one mesh give what each gives alone (same steps)."""
    pytest.importorskip("fipy")
    from granlog_validation.fipy_model import Column, solve_fipy_columns

    r1 = np.random.default_rng(1).uniform(0, 1, 8)
    r2 = refine_initial(np.random.default_rng(2).uniform(0, 1, 4), 0.5)
    t = np.array([0.0, 0.5, 1.0])
    both = solve_fipy_columns([Column(r1), Column(r2, dz=0.5, law="fermi")], t, tol=1e-4)
    sched = both[0].info["schedule"]
    one = solve_fipy_columns([Column(r1)], t, schedule=sched)[0]
    two = solve_fipy_columns([Column(r2, dz=0.5, law="fermi")], t, schedule=sched)[0]
    np.testing.assert_allclose(both[0].rho, one.rho, atol=1e-12)
    np.testing.assert_allclose(both[1].rho, two.rho, atol=1e-12)


@fipy_only
def test_fipy_is_first_order_in_dt():
    pytest.importorskip("fipy")
    from granlog_validation.fipy_model import refine_schedule, solve_fipy

    r0 = np.random.default_rng(5).uniform(0, 1, 10)
    t = np.array([0.0, 0.5, 1.0, 1.5])
    ref = solve_reference(r0, t)
    sched = np.linspace(0.05, 1.5, 30)
    sched = np.union1d(sched, t[1:])
    err = []
    for factor in (1, 2, 4):
        s = refine_schedule(sched, t, factor)
        err.append(np.max(np.abs(solve_fipy(r0, t, schedule=s).density - ref.density)))
    p = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all(np.abs(p - 1) < 0.15), p


@fipy_only
def test_quick_suite_passes_and_writes_its_report(tmp_path):
    pytest.importorskip("fipy")
    pytest.importorskip("matplotlib")
    xr = pytest.importorskip("xarray")
    from granlog_validation.runner import main

    out = tmp_path / "v"
    assert main(["--quick", "-o", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "**Result: PASSED**" in text
    for needle in ("Which mean-field prefactor", "Eq. (30) become accurate", "Continuum limit",
                   "observed order", "Mass conservation"):
        assert needle in text
    for png in ("fipy_dz1.png", "density.png", "interface.png", "profiles.png",
                "meanfield.png", "continuum.png"):
        assert (out / png).stat().st_size > 10_000
    ds = xr.open_dataset(out / "curves.nc", group="lattice", engine="netcdf4")
    assert "Eq. (9) (suite)" in list(ds["curve"].values)
    assert np.isfinite(ds["density"].sel(curve="Eq. (9) (suite)")).all()
    ds.close()
    cont = xr.open_dataset(out / "curves.nc", group="continuum", engine="netcdf4")
    assert cont.sizes["curve"] >= 3
    cont.close()


def test_cli_exposes_validate():
    from granlog.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["validate", "--quick", "-o", "somewhere"])
    assert args.quick and args.output == "somewhere"
    assert args._module.HELP
    default = parser.parse_args(["validate"])
    assert default.output == "validation-out" and not default.quick


@fipy_only
def test_fipy_on_a_finer_grid_matches_the_semi_discrete_eq6():
    pytest.importorskip("fipy")
    from granlog_validation.fipy_model import solve_fipy

    r0 = refine_initial(np.random.default_rng(4).uniform(0, 1, 6), 0.5)
    t = np.array([0.0, 0.5, 1.0])
    f = solve_fipy(r0, t, dz=0.5, tol=1e-6, convention="centre")
    ref = solve_reference(r0, t, dz=0.5, convention="centre")
    assert np.max(np.abs(f.density - ref.density)) < 1e-4
    assert f.mass_drift() < 1e-12


@fipy_only
@pytest.mark.slow
def test_fipy_default_control_meets_1e4_to_late_times():
    """The acceptance number on a second seed and both laws, to t = 1e4 (minutes)."""
    pytest.importorskip("fipy")
    from granlog_validation.config import log_times
    from granlog_validation.fipy_model import Column, solve_fipy_columns

    r0 = np.random.default_rng(11).uniform(0, 1, 48)
    t = log_times(1e4, 8)
    laws = ("exponential", "fermi")
    out = solve_fipy_columns([Column(r0, law=law) for law in laws], t)
    for law, f in zip(laws, out, strict=True):
        ref = solve_reference(r0, t, law=law)
        assert np.max(np.abs(f.density - ref.density)) <= 1e-4, law
        assert f.mass_drift() <= 1e-10


def test_failed_check_gives_nonzero_exit(monkeypatch, tmp_path):
    pytest.importorskip("fipy")
    import granlog_validation.runner as runner
    from granlog.cli import main as granlog_main

    seen = {}

    def fake(cfg, outdir, *, plots=True, log=print):
        seen["cfg"], seen["outdir"] = cfg, outdir
        return [], False

    monkeypatch.setattr(runner, "run_suite", fake)
    assert runner.main(["--quick", "-o", str(tmp_path)]) == 1
    assert seen["cfg"].name == "quick"
    assert granlog_main(["validate", "-o", str(tmp_path)]) == 1
    assert seen["cfg"].name == "full" and seen["outdir"] == str(tmp_path)
    monkeypatch.setattr(runner, "run_suite", lambda *a, **k: ([], True))
    assert granlog_main(["validate", "--quick", "--no-plots"]) == 0
