"""Shared pieces of the tests: small controllers written as a user would, and a short suite."""

import shutil
from pathlib import Path

import numpy as np
import pytest

import armlab

# Summary keys that measure the machine, not the run.
WALL = {"wall_s", "steps_per_s"}


def same_run(a: dict, b: dict, controller=None) -> None:
    """Two summaries of one run, bit for bit but for wall time (and the controller's name)."""
    skip = WALL | ({"controller"} if controller else set())
    assert {k: v for k, v in a.items() if k not in skip} == {k: v for k, v in b.items() if k not in skip}


class CartesianCT(armlab.Controller):
    """Cartesian computed torque on the nominal model, eqs. (4)-(6) of the paper:
    U = Ẍ_d + K_D Ė + K_P E (6), F = D* U + h* (5), with D* = J⁻ᵀ D J⁻¹ and
    h* = J⁻ᵀ h − D* J̇q̇ (4), and τ = Jᵀ F."""

    name = "py_ct"
    description = "Cartesian computed torque in Python (eqs. 5-6)"

    def __init__(self, kp, kd):
        self.kp, self.kd = np.asarray(kp), np.asarray(kd)

    def control(self, obs):
        m, q, qd = obs.model, obs.q, obs.qd
        J = m.J(q)
        e = obs.x_des - obs.x
        ed = obs.xd_des - obs.xd
        u = obs.xdd_des + self.kd @ ed + self.kp @ e  # eq. (6)
        j_inv = np.linalg.inv(J)
        d_star = j_inv.T @ m.D(q) @ j_inv  # eq. (4)
        h_star = j_inv.T @ m.h(q, qd) - d_star @ m.Jdot_qd(q, qd)  # eq. (4)
        return J.T @ (d_star @ u + h_star)  # eq. (5), τ = Jᵀ F


class IntegralCT(CartesianCT):
    """Cartesian computed torque with a bias learned online and added to U, as scheme 3 adds its
    Φ (eq. 16): Φ ← Φ + γ T v with v = K_D Ė + K_P E, the training signal of eq. (11) without
    Ë (which a controller does not sense). It returns its whole command as a dict, and keeps
    every one in ``trace``."""

    name = "py_ict"
    description = "Cartesian computed torque with an integral bias in U, in Python"
    phi_unit = "m/s²"

    def __init__(self, kp, kd, period_s, gamma=5.0, l1_after=None):
        super().__init__(kp, kd)
        self.period_s, self.gamma, self.l1_after = period_s, gamma, l1_after

    def reset(self):
        self.phi = None
        self.trace = []

    def control(self, obs):
        m, q, qd = obs.model, obs.q, obs.qd
        J = m.J(q)
        e, ed = obs.x_des - obs.x, obs.xd_des - obs.xd
        v = self.kd @ ed + self.kp @ e
        self.phi = (0 if self.phi is None else self.phi) + self.gamma * self.period_s * v
        u = obs.xdd_des + self.kd @ ed + self.kp @ e + self.phi  # eqs. (6) and (16)
        j_inv = np.linalg.inv(J)
        d_star = j_inv.T @ m.D(q) @ j_inv  # eq. (4)
        f = d_star @ u + j_inv.T @ m.h(q, qd) - d_star @ m.Jdot_qd(q, qd)  # eqs. (4), (5)
        l1 = float(np.abs(self.phi).sum())
        if self.l1_after is not None and obs.t >= self.l1_after:
            l1 = 2e6  # past the runner's bound of 1e6 on Σ|w|
        cmd = {"tau": J.T @ f, "u": u, "f": f, "phi": self.phi.copy(), "v": v, "param_l1": l1}
        self.trace.append(cmd)
        return cmd


class PDGravity(armlab.Controller):
    """τ = Jᵀ(k_P (X_d − X) + k_D (Ẋ_d − Ẋ)) + g(q), g(q) = h(q, 0) on the nominal model; k_P is
    the rate that margins scans (k_D kept at its own value)."""

    name = "pd"
    description = "Cartesian PD plus gravity, in Python"
    params = {"kp": 3000.0, "kd": 300.0}
    rate = ("kp", "k_P", 100.0, 10000.0)

    def reset(self):
        self.calls = 0

    def control(self, obs):
        self.calls += 1
        m = obs.model
        f = self.params["kp"] * (obs.x_des - obs.x) + self.params["kd"] * (obs.xd_des - obs.xd)
        return m.J(obs.q).T @ f + m.h(obs.q, np.zeros_like(obs.q))


@pytest.fixture(scope="session")
def paper():
    return armlab.load_scenario()


def two_of(tmp_path_factory, suite_name: str) -> Path:
    """Two scenarios of a suite of the repository (their `base =` files beside them, as in the
    repository), in a folder of their own."""
    root = tmp_path_factory.mktemp("scenarios") / "scenarios"
    shutil.copytree(armlab.scenarios_dir(), root)
    suite = root / suite_name
    for f in suite.glob("*.toml"):
        if f.name not in ("viscous.toml", "coulomb_0p5.toml"):
            f.unlink()
    return suite


@pytest.fixture(scope="session")
def short_suite(tmp_path_factory) -> Path:
    """Two scenarios of the robustness suite."""
    return two_of(tmp_path_factory, "robustness")


@pytest.fixture(scope="session")
def short_suite_three_link(tmp_path_factory) -> Path:
    """The same two effects from the three-link suite."""
    return two_of(tmp_path_factory, "robustness_three_link")


@pytest.fixture(scope="session")
def three_link():
    return armlab.load_scenario(armlab.scenarios_dir() / "three_link.toml")


SHORT = {"timing.duration_s": 4.0}
