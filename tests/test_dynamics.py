"""Pinocchio vs the CasADi twin vs the closed form of spec 1.3; Jacobians vs finite differences; energy."""

import numpy as np
import pinocchio as pin
import pytest

from workbench.models.double_pendulum.parameters import load_parameters
from workbench.models.double_pendulum.pinocchio_model import PinocchioDynamics, build_pinocchio_model, to_urdf
from workbench.models.double_pendulum.symbolic import SymbolicDynamics, symbolic_dynamics


def closed_form(p, x, u):
    """Spec 1.3, typed out independently of the model code."""
    q1, q2, dq1, dq2 = x
    c2, s2, h = np.cos(q2), np.sin(q2), p.m2 * p.l1 * p.r2
    M = np.array(
        [
            [p.I1 + p.I2 + p.m2 * p.l1**2 + 2 * h * c2 + p.gr**2 * p.Ir + p.Ir, p.I2 + h * c2 - p.gr * p.Ir],
            [p.I2 + h * c2 - p.gr * p.Ir, p.I2 + p.gr**2 * p.Ir],
        ]
    )
    C = np.array([[-2 * h * s2 * dq2, -h * s2 * dq2], [h * s2 * dq1, 0.0]])
    G = np.array(
        [
            -p.m1 * p.g * p.r1 * np.sin(q1) - p.m2 * p.g * (p.l1 * np.sin(q1) + p.r2 * np.sin(q1 + q2)),
            -p.m2 * p.g * p.r2 * np.sin(q1 + q2),
        ]
    )
    F = np.array([p.b1 * dq1 + p.cf1 * np.arctan(100 * dq1), p.b2 * dq2 + p.cf2 * np.arctan(100 * dq2)])
    ddq = np.linalg.solve(M, u - C @ np.array([dq1, dq2]) + G - F)
    kinetic = 0.5 * np.array([dq1, dq2]) @ M @ np.array([dq1, dq2])
    potential = -p.m1 * p.g * p.r1 * np.cos(q1) - p.m2 * p.g * (p.l1 * np.cos(q1) + p.r2 * np.cos(q1 + q2))
    return np.array([dq1, dq2, *ddq]), M, kinetic, potential


def random_params(rng):
    base = load_parameters("model_1.0")
    scale = lambda: rng.uniform(0.6, 1.4)  # noqa: E731
    m1, m2, r1, r2 = base.m1 * scale(), base.m2 * scale(), base.r1 * scale(), base.r2 * scale()
    return base.replace(
        m1=m1, m2=m2, l1=base.l1 * scale(), l2=base.l2 * scale(), r1=r1, r2=r2,
        I1=m1 * r1**2 * rng.uniform(1.0, 2.0), I2=m2 * r2**2 * rng.uniform(1.0, 2.0), Ir=rng.uniform(0, 2e-4),
        gr=rng.uniform(1, 10), b1=rng.uniform(-0.1, 0.1), b2=rng.uniform(-0.1, 0.1), cf1=rng.uniform(-0.2, 0.2),
        cf2=rng.uniform(-0.2, 0.2), g=rng.uniform(5, 12),
    )  # fmt: skip


@pytest.mark.parametrize("trial", range(20))
def test_pinocchio_casadi_closed_form_agree(trial):
    rng = np.random.default_rng(trial)
    p = random_params(rng)
    x = rng.uniform([-7, -7, -15, -15], [7, 7, 15, 15])
    u = rng.uniform(-5, 5, 2)
    expected, M, kinetic, potential = closed_form(p, x, u)
    pin_dyn = PinocchioDynamics(p)
    sym = symbolic_dynamics()
    np.testing.assert_allclose(pin_dyn.mass_matrix(x[:2]), M, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(sym.mass_matrix(x[:2], p.vector())), M, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pin_dyn.rhs(x, u), expected, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.array(sym.rhs(x, u, p.vector())).ravel(), expected, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(pin_dyn.energy(x), (kinetic, potential), rtol=1e-12, atol=1e-12)
    T, V = sym.energy(x, p.vector())
    np.testing.assert_allclose([float(T), float(V)], [kinetic, potential], rtol=1e-12, atol=1e-12)


def test_urdf_round_trip_gives_the_same_rigid_body_dynamics():
    p = load_parameters("model_1.0")
    from_urdf = pin.buildModelFromXML(to_urdf(p))
    built = build_pinocchio_model(p)
    assert from_urdf.nq == 2 and from_urdf.nv == 2  # revolute, not the 2-number continuous joint
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, v = rng.normal(size=2), rng.normal(size=2)
        d1, d2 = from_urdf.createData(), built.createData()
        np.testing.assert_allclose(pin.crba(from_urdf, d1, q), pin.crba(built, d2, q), atol=1e-14)
        np.testing.assert_allclose(pin.nonLinearEffects(from_urdf, d1, q, v), pin.nonLinearEffects(built, d2, q, v),
                                   atol=1e-13)  # fmt: skip


def test_twin_is_read_from_the_pinocchio_model():
    p = load_parameters("model_1.0")
    model = build_pinocchio_model(p)
    model.jointPlacements[2] = pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.25]))  # a different chain
    with pytest.raises(ValueError, match="does not match"):
        SymbolicDynamics(model, p)


def _fd_jacobian(f, z, eps=1e-6):
    cols = []
    for i in range(z.size):
        dz = np.zeros_like(z)
        dz[i] = eps
        cols.append((f(z + dz) - f(z - dz)) / (2 * eps))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("trial", range(5))
def test_jacobians_match_finite_differences(trial):
    rng = np.random.default_rng(100 + trial)
    p = random_params(rng).vector()
    x, u = rng.uniform(-3, 3, 4), rng.uniform(-3, 3, 2)
    sym = symbolic_dynamics()
    A, B = (np.array(m) for m in sym.jacobians(x, u, p))
    f = lambda xx, uu: np.array(sym.rhs(xx, uu, p)).ravel()  # noqa: E731
    np.testing.assert_allclose(A, _fd_jacobian(lambda z: f(z, u), x), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(B, _fd_jacobian(lambda z: f(x, z), u), rtol=1e-6, atol=1e-6)
    Ad, Bd = (np.array(m) for m in sym.rk4_jacobians(x, u, p, 0.01))
    step = lambda xx, uu: np.array(sym.rk4_step(xx, uu, p, 0.01)).ravel()  # noqa: E731
    np.testing.assert_allclose(Ad, _fd_jacobian(lambda z: step(z, u), x), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(Bd, _fd_jacobian(lambda z: step(x, z), u), rtol=1e-6, atol=1e-7)


def test_energy_is_conserved_without_friction_and_torque():
    p = load_parameters("model_1.0").replace(b1=0.0, b2=0.0, cf1=0.0, cf2=0.0)
    sym = symbolic_dynamics()
    step = sym.rk4_step.mapaccum(5000)
    x0 = np.array([2.0, -1.0, 0.5, 3.0])
    traj = np.array(step(x0, np.zeros((2, 5000)), p.vector(), 0.001))  # 5 s of chaotic motion
    energies = [sum(float(e) for e in sym.energy(traj[:, k], p.vector())) for k in range(0, 5000, 250)]
    e0 = sum(float(e) for e in sym.energy(x0, p.vector()))
    np.testing.assert_allclose(energies, e0, rtol=0, atol=1e-7 * max(1.0, abs(e0)))
    # and friction dissipates it
    damped = load_parameters("model_1.0").vector()
    traj_d = np.array(step(x0, np.zeros((2, 5000)), damped, 0.001))
    assert sum(float(e) for e in sym.energy(traj_d[:, -1], damped)) < e0 - 0.1
