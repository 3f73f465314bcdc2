//! Building the run a scenario describes: the true arm and the controller's model, the plant,
//! the path, the controller and the runner's settings.

use super::Scenario;
use super::schema::{EventFile, MassModel, TrajectoryFile};
use crate::arm::{Arm, Link, Singularity, VecN};
use crate::control::{ControllerId, Gains};
use crate::plant::{ArmSpec, JointFriction, Payload, RapierArm, RapierSettings, WorldKey};
use crate::sim::{Event, EventKind, Io, RunConfig, Timing};
use crate::trajectory::{Circle, JointSines, MinJerk, Trajectory};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

impl Scenario {
    fn link_params<const N: usize>(&self, model: MassModel, masses: &[f64]) -> Arm<N> {
        let a = &self.arm;
        let links = std::array::from_fn(|i| match model {
            MassModel::PointMass => Link::point_mass(a.lengths_m[i], masses[i]),
            MassModel::UniformRod => Link::uniform_rod(a.lengths_m[i], masses[i]),
            MassModel::Custom => Link {
                length_m: a.lengths_m[i],
                mass_kg: masses[i],
                com_m: a
                    .com_m
                    .as_ref()
                    .map(|c| c[i])
                    .unwrap_or([a.lengths_m[i], 0.0]),
                inertia_kgm2: a.inertia_kgm2.as_ref().map(|v| v[i]).unwrap_or(0.0),
            },
        });
        Arm {
            links,
            gravity_mps2: a.gravity_mps2,
        }
    }

    /// The true arm's parameters, for N = [`Scenario::links`].
    pub fn true_arm<const N: usize>(&self) -> Arm<N> {
        self.link_params(self.arm.mass_model, &self.arm.masses_kg)
    }

    /// The controller's (wrong) model of the arm.
    pub fn nominal_arm<const N: usize>(&self) -> Arm<N> {
        let m = &self.model;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x6d6f_64656c); // "model"
        let mut draw = || {
            if m.perturbation > 0.0 {
                rng.gen_range(1.0 - m.perturbation..=1.0 + m.perturbation)
            } else {
                1.0
            }
        };
        let mf: [f64; N] = std::array::from_fn(|i| m.mass_factors[i] * draw());
        let inf: [f64; N] = std::array::from_fn(|i| m.inertia_factors[i] * draw());
        // The model keeps the true link geometry; a different mass model re-derives the inertia.
        let base = self.link_params::<N>(
            m.mass_model.unwrap_or(self.arm.mass_model),
            &self.arm.masses_kg,
        );
        base.scaled(mf, inf)
    }

    /// The true plant's spec.
    pub fn arm_spec<const N: usize>(&self) -> ArmSpec<N> {
        let a = &self.arm;
        ArmSpec {
            arm: self.true_arm(),
            friction: std::array::from_fn(|i| JointFriction {
                coulomb_nm: a.coulomb_nm[i],
                viscous_nms: a.viscous_nms[i],
            }),
            limits: std::array::from_fn(|i| match (&a.limits_lower_rad, &a.limits_upper_rad) {
                (Some(lo), Some(hi)) => Some([lo[i], hi[i]]),
                _ => None,
            }),
            q0: VecN::from(Self::per_link::<N>(&a.q0_rad)),
            qd0: VecN::from(Self::per_link::<N>(&a.qd0_radps)),
        }
    }

    /// The rapier solver settings.
    pub fn rapier_settings(&self) -> RapierSettings {
        RapierSettings {
            substeps: self.arm.solver.substeps,
            pgs_iterations: self.arm.solver.pgs_iterations,
        }
    }

    /// The rapier plant.
    pub fn rapier_plant<const N: usize>(&self) -> RapierArm<N> {
        RapierArm::new(self.arm_spec(), self.rapier_settings())
    }

    /// The physics settings this scenario's arm needs of a rapier world it shares with others.
    pub fn world_key(&self) -> WorldKey {
        WorldKey::new(
            self.rapier_settings(),
            self.timing.physics_dt_s,
            self.arm.gravity_mps2,
        )
    }

    /// The desired path. Its φ (3 links), where the file leaves it out, is the start pose's.
    pub fn trajectory<const N: usize>(&self) -> Box<dyn Trajectory<N> + Send + Sync> {
        let arm = self.true_arm::<N>();
        let start = arm.task_position(&self.q0::<N>());
        let start_phi = if N > 2 { start[N - 1] } else { 0.0 };
        match &self.trajectory {
            TrajectoryFile::JointSines { joints } => Box::new(JointSines {
                arm,
                joints: std::array::from_fn(|i| joints[i]),
            }),
            TrajectoryFile::Circle(c) => Box::new(Circle {
                phi_rad: Some(c.phi_rad.unwrap_or(start_phi)),
                ..*c
            }),
            TrajectoryFile::MinJerk {
                to_m,
                to_phi_rad,
                duration_s,
            } => Box::new(MinJerk {
                from_m: start,
                to_m: VecN::from_fn(|i, _| match i {
                    0 | 1 => to_m[i],
                    _ => to_phi_rad.unwrap_or(start_phi),
                }),
                duration_s: *duration_s,
            }),
        }
    }

    /// The singularity handling of the Cartesian controllers and the joint-space reference.
    pub fn singularity(&self) -> Singularity {
        Singularity {
            det_threshold: self.controller.singular_det,
            ..Singularity::default()
        }
    }

    /// The task-space PD gains of `[controller]` (eq. 6).
    pub fn gains<const N: usize>(&self) -> Gains<N> {
        Gains::diag(
            Self::per_link::<N>(&self.controller.kp),
            Self::per_link::<N>(&self.controller.kd),
        )
    }

    /// The start pose, in rad.
    pub fn q0<const N: usize>(&self) -> VecN<N> {
        VecN::from(Self::per_link::<N>(&self.arm.q0_rad))
    }

    /// The runner's settings for a run of `controller`.
    pub fn run_config<const N: usize>(&self, controller: ControllerId) -> RunConfig<N> {
        let arm = self.true_arm::<N>();
        let events = self
            .events
            .iter()
            .map(|e| Event {
                t_s: e.t_s(),
                kind: match e {
                    EventFile::AttachPayload {
                        mass_kg,
                        link,
                        at_m,
                        name,
                        ..
                    } => {
                        let link = link.unwrap_or(N - 1);
                        EventKind::AttachPayload {
                            name: name.clone(),
                            payload: Payload {
                                link,
                                mass_kg: *mass_kg,
                                at_m: at_m.unwrap_or([arm.links[link].length_m, 0.0]),
                            },
                        }
                    }
                    EventFile::DetachPayload { name, .. } => {
                        EventKind::DetachPayload { name: name.clone() }
                    }
                    EventFile::SetFriction {
                        joint,
                        coulomb_nm,
                        viscous_nms,
                        ..
                    } => EventKind::SetFriction {
                        joint: *joint,
                        friction: JointFriction {
                            coulomb_nm: *coulomb_nm,
                            viscous_nms: *viscous_nms,
                        },
                    },
                    EventFile::ForcePulse {
                        force_n,
                        duration_s,
                        ..
                    } => EventKind::ForcePulse {
                        force_n: *force_n,
                        duration_s: *duration_s,
                    },
                    EventFile::FreezeLearning { .. } => EventKind::Learning { on: false },
                    EventFile::UnfreezeLearning { .. } => EventKind::Learning { on: true },
                },
            })
            .collect();
        RunConfig {
            name: self.name.clone(),
            controller,
            timing: Timing {
                duration_s: self.timing.duration_s,
                control_period_s: self.timing.control_period_s,
                physics_dt_s: self.timing.physics_dt_s,
            },
            events,
            io: Io {
                torque_limit_nm: VecN::from(
                    self.io
                        .torque_limit_nm
                        .as_deref()
                        .map_or([f64::INFINITY; N], Self::per_link::<N>),
                ),
                delay_periods: self.io.delay_periods,
                delay_steps: self.io.delay_steps,
                q_noise_rad: self.io.q_noise_rad,
                qd_noise_radps: self.io.qd_noise_radps,
                noise_seed: self.seed ^ 0x006e_6f69_7365, // "noise"
            },
            max_error_m: arm.reach_m(),
        }
    }
}
