//! Which controller runs, and the two facts that set the four NN schemes apart: where Φ enters
//! the control law ([`Scheme::inject`]) and the gradient factor G ([`Scheme::gradient_factor`]).

use crate::arm::{Cartesian, MatN, VecN, inverse};
use serde::{Deserialize, Serialize};

/// Which controller runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// Computed torque alone on the wrong model: the baseline.
    Ct,
    /// Scheme 1: Φ_τ added to the joint torque (eq. 9).
    Tau,
    /// Scheme 2: Φ_f added to the Cartesian force (eq. 13).
    Force,
    /// Scheme 3: Φ_u added to the control input U (eq. 16).
    U,
    /// Scheme 4: Φ_x added to the reference trajectory X_d (eq. 19).
    Xd,
    /// Computed torque on the exact model: the upper bound.
    Oracle,
    /// Slotine–Li adaptive computed torque in joint space (a baseline from the field).
    Adaptive,
    /// Lewis, Yeşildirek & Liu's two-layer NN controller with e-modification (a baseline).
    Lewis,
}

impl Scheme {
    /// Every controller: the paper's table (baseline, schemes 1–4, oracle), then the two
    /// baselines from the field, so the paper's rows keep their places.
    pub const ALL: [Scheme; 8] = [
        Scheme::Ct,
        Scheme::Tau,
        Scheme::Force,
        Scheme::U,
        Scheme::Xd,
        Scheme::Oracle,
        Scheme::Adaptive,
        Scheme::Lewis,
    ];

    /// The four NN schemes of the paper.
    pub const NN: [Scheme; 4] = [Scheme::Tau, Scheme::Force, Scheme::U, Scheme::Xd];

    /// The two joint-space baselines from the field.
    pub const BASELINES: [Scheme; 2] = [Scheme::Adaptive, Scheme::Lewis];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Ct => "ct",
            Scheme::Tau => "tau",
            Scheme::Force => "force",
            Scheme::U => "u",
            Scheme::Xd => "xd",
            Scheme::Oracle => "oracle",
            Scheme::Adaptive => "adaptive",
            Scheme::Lewis => "lewis",
        }
    }

    /// Parse a name as used in files and on the command line.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|x| x.name() == s)
    }

    /// True for the paper's four schemes, which carry the network of eqs. (22–24) (not Lewis's).
    pub fn has_nn(self) -> bool {
        Self::NN.contains(&self)
    }

    /// True for every controller that adapts online: the four schemes and the two baselines.
    pub fn learns(self) -> bool {
        self.has_nn() || Self::BASELINES.contains(&self)
    }

    /// The scenario keys that set this controller's learning rate, which a sweep's
    /// `controller.nn.eta.{scheme}` axis sets for it: η for the four schemes, Γ's γ for
    /// `adaptive`, and both of F's f and G's g for `lewis`. Empty for ct and the oracle.
    pub fn rate_keys(self) -> &'static [&'static str] {
        match self {
            Scheme::Tau => &["controller.nn.eta.tau"],
            Scheme::Force => &["controller.nn.eta.force"],
            Scheme::U => &["controller.nn.eta.u"],
            Scheme::Xd => &["controller.nn.eta.xd"],
            Scheme::Adaptive => &["controller.adaptive.gamma"],
            Scheme::Lewis => &["controller.lewis.f", "controller.lewis.g"],
            Scheme::Ct | Scheme::Oracle => &[],
        }
    }

    /// Where Φ enters the control law, as (Φ_u-like term added to U, term added to F, term added
    /// to τ): the single place where the schemes differ in their law.
    ///
    /// τ = Jᵀ(D̂*(U + a) + ĥ* + b) + c, with
    /// - scheme 1 (eq. 9):  c = Φ_τ;
    /// - scheme 2 (eq. 13): b = Φ_f (with ĥ*, as corrected);
    /// - scheme 3 (eq. 16): a = Φ_u;
    /// - scheme 4 (eq. 19): a = K_P Φ_x, since X_d + Φ_x enters U only through K_P(X_d + Φ_x − X).
    pub(super) fn inject<const N: usize>(self, phi: &VecN<N>, kp: &MatN<N>) -> [VecN<N>; 3] {
        let z = VecN::zeros();
        match self {
            Scheme::Tau => [z, z, *phi],
            Scheme::Force => [z, *phi, z],
            Scheme::U => [*phi, z, z],
            Scheme::Xd => [kp * phi, z, z],
            Scheme::Ct | Scheme::Oracle | Scheme::Adaptive | Scheme::Lewis => [z, z, z],
        }
    }

    /// The gradient factor G with v = d − GΦ (corrected eqs. 23–24).
    ///
    /// - scheme 1: G = D̂*⁻¹ J⁻ᵀ (eq. 10);
    /// - scheme 2: G = D̂*⁻¹ (eq. 14);
    /// - scheme 3: G = I (eq. 17);
    /// - scheme 4: G = K'_P, the paper's 0.01 K_P in place of K_P (eq. 20 and §6).
    pub(super) fn gradient_factor<const N: usize>(
        self,
        cart: &Cartesian<N>,
        kp_train: &MatN<N>,
    ) -> MatN<N> {
        // D̂* is symmetric positive definite away from singular J; a failed inverse gives G = 0,
        // which pauses learning rather than corrupting it.
        let d_star_inv = || inverse(&cart.d_star).unwrap_or_else(MatN::zeros);
        match self {
            Scheme::Tau => d_star_inv() * cart.j_inv.transpose(),
            Scheme::Force => d_star_inv(),
            Scheme::U => MatN::identity(),
            Scheme::Xd => *kp_train,
            Scheme::Ct | Scheme::Oracle | Scheme::Adaptive | Scheme::Lewis => MatN::zeros(),
        }
    }
}

impl std::fmt::Display for Scheme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
