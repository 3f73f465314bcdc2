//! What a log draws of an arm ([`ArmDrawing`]): its frames on `/tf` (the links, or their
//! segments; the rotors; the pendulum) and its `/scene` (a box per link or segment, a disc per
//! rotor, the pendulum, the wall, the tool, the desired path) and, for an arm with a wall, the
//! contact point and force on `/scene/contact` at every logged instant.

use super::fields::hidden_fields;
use crate::plant::{Contact, HiddenKinds, Structure};
use crate::scenario::Scenario;
use crate::sim::Record;
use foxglove::messages::{
    Color, CubePrimitive, LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, Timestamp, Vector3, line_primitive,
};

/// Where a frame's rotation about z comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Turn {
    /// None (the end effector on its link).
    Fixed,
    /// Joint angle q_i.
    Joint(usize),
    /// Inner joint n of the flexible links (link by link).
    Segment(usize),
    /// Rotor i's angle over its gear ratio, θ_i.
    Rotor(usize),
    /// The pendulum's joint against the tool.
    Pendulum,
}

/// One frame of `/tf`: parent, child, translation along the parent's x in m, rotation.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Frame {
    pub(super) parent: String,
    pub(super) child: String,
    pub(super) x_m: f64,
    pub(super) turn: Turn,
}

/// What a log draws of an arm.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmDrawing {
    /// Link lengths, in m.
    pub lengths_m: Vec<f64>,
    /// Segments per link (1 for rigid links).
    pub segments: usize,
    /// Rotors at the joints (drives and armature).
    pub rotors: bool,
    /// The pendulum's rod length, in m.
    pub pendulum_m: Option<f64>,
    /// The wall and the tool's ball.
    pub contact: Option<Contact>,
    /// The hidden states the arm has (empty for a rigid arm: no `/arm/hidden` channel).
    pub hidden: HiddenKinds,
    /// The structural effects' names, for the log's metadata.
    pub effects: Vec<&'static str>,
    /// Which angle the encoders read (`link` or `rotor`).
    pub measure: &'static str,
}

impl ArmDrawing {
    /// A rigid arm with links of these lengths.
    pub fn rigid(lengths_m: &[f64]) -> Self {
        Self::of_structure(lengths_m, &Structure::<1>::default())
    }

    /// The true arm of `scenario`.
    pub fn of(scenario: &Scenario) -> Self {
        crate::with_links!(scenario.links(), |N| Self::of_structure(
            &scenario.arm.lengths_m,
            &scenario.structure::<N>()
        ))
    }

    fn of_structure<const N: usize>(lengths_m: &[f64], s: &Structure<N>) -> Self {
        Self {
            lengths_m: lengths_m.to_vec(),
            segments: s.segments(),
            rotors: s.drive.is_some() || s.armature_kgm2.is_some(),
            pendulum_m: s.pendulum.map(|p| p.length_m),
            contact: s.contact,
            hidden: HiddenKinds::of(s),
            effects: s.effect_names(),
            measure: match s.drive.map(|d| d.measure) {
                Some(crate::plant::Measure::Rotor) => "rotor",
                _ => "link",
            },
        }
    }

    /// True when the log has the `/arm/hidden` channel.
    pub fn has_hidden(&self) -> bool {
        !self.hidden.is_empty()
    }

    /// The `hidden` metadata record's entries: topic, effects, fields, what the encoders read.
    pub fn metadata(&self) -> Vec<(&'static str, String)> {
        vec![
            ("topic", super::topics::HIDDEN.to_string()),
            ("effects", self.effects.join(",")),
            ("fields", hidden_fields(&self.hidden).join(",")),
            ("measure", self.measure.to_string()),
        ]
    }

    /// The name of segment `j` of link `i` (from 0): `link{i+1}`, then `link{i+1}_{j}`.
    fn segment_frame(i: usize, j: usize) -> String {
        if j == 0 {
            format!("link{}", i + 1)
        } else {
            format!("link{}_{j}", i + 1)
        }
    }

    /// The frames of `/tf`, parents before children: `world`, the links' segments, `ee`, then the
    /// rotors and the pendulum. For a rigid arm: `world` → `link1` → … → `linkN` → `ee`.
    pub(super) fn frames(&self) -> Vec<Frame> {
        let k = self.segments;
        let mut out = Vec::new();
        let (mut parent, mut x) = ("world".to_string(), 0.0);
        let mut inner = 0;
        let mut rotors = Vec::new();
        for (i, &l) in self.lengths_m.iter().enumerate() {
            if self.rotors {
                rotors.push(Frame {
                    parent: parent.clone(),
                    child: format!("rotor{}", i + 1),
                    x_m: x,
                    turn: Turn::Rotor(i),
                });
            }
            for j in 0..k {
                let child = Self::segment_frame(i, j);
                let turn = if j == 0 {
                    Turn::Joint(i)
                } else {
                    inner += 1;
                    Turn::Segment(inner - 1)
                };
                out.push(Frame {
                    parent: std::mem::replace(&mut parent, child.clone()),
                    child,
                    x_m: x,
                    turn,
                });
                x = l / k as f64;
            }
        }
        out.push(Frame {
            parent,
            child: "ee".into(),
            x_m: x,
            turn: Turn::Fixed,
        });
        out.extend(rotors);
        if self.pendulum_m.is_some() {
            out.push(Frame {
                parent: "ee".into(),
                child: "pendulum".into(),
                x_m: 0.0,
                turn: Turn::Pendulum,
            });
        }
        out
    }

    /// Each frame's rotation at instant `r`, in rad, into `out`.
    pub(super) fn angles<const N: usize>(frames: &[Frame], r: &Record<N>, out: &mut Vec<f64>) {
        out.clear();
        let h = &r.hidden;
        out.extend(frames.iter().map(|f| match f.turn {
            Turn::Fixed => 0.0,
            Turn::Joint(i) => r.q[i],
            Turn::Segment(n) => h.segments().get(n).copied().unwrap_or(0.0),
            Turn::Rotor(i) => h.rotor_rad[i],
            Turn::Pendulum => h.pendulum_joint_rad,
        }));
    }

    /// The `/scene` message written at t = 0: every body, locked to its frame, the wall and the
    /// desired path.
    pub(super) fn scene(&self, path_xy: &[[f64; 2]]) -> SceneUpdate {
        let k = self.segments;
        let mut entities = Vec::new();
        for (i, &l) in self.lengths_m.iter().enumerate() {
            for j in 0..k {
                let len = l / k as f64;
                let bar = cube(0.5 * len, 0.0, [len, 0.04, 0.04], link_blue());
                let joint = if j == 0 {
                    ball(0.0, 0.0, 0.08, color(0.2, 0.2, 0.2))
                } else {
                    ball(0.0, 0.0, 0.04, color(0.4, 0.4, 0.4))
                };
                let id = Self::segment_frame(i, j);
                entities.push(entity(&id, vec![bar], vec![joint], vec![]));
            }
        }
        let tool = self.contact.map_or(0.06, |c| 2.0 * c.tool_radius_m);
        entities.push(entity(
            "ee",
            vec![],
            vec![ball(0.0, 0.0, tool, color(0.85, 0.2, 0.2))],
            vec![],
        ));
        if self.rotors {
            for i in 0..self.lengths_m.len() {
                // A disc behind the joint with a radial mark that turns with θ: against the
                // link's bar it shows the deflection.
                let disc = ball(
                    0.0,
                    0.0,
                    0.14,
                    Color {
                        a: 0.5,
                        ..color(0.2, 0.7, 0.3)
                    },
                );
                let mark = line(&[[0.0, 0.0], [0.1, 0.0]], 0.015, color(0.1, 0.45, 0.15));
                let id = format!("rotor{}", i + 1);
                entities.push(entity(&id, vec![], vec![disc], vec![mark]));
            }
        }
        if let Some(len) = self.pendulum_m {
            let rod = line(&[[0.0, 0.0], [len, 0.0]], 0.012, color(0.45, 0.3, 0.1));
            let bob = ball(len, 0.0, 0.08, color(0.75, 0.5, 0.1));
            entities.push(entity("pendulum", vec![], vec![bob], vec![rod]));
        }
        if let Some(c) = self.contact {
            let ([x, y], angle) = c.wall_pose();
            let (s, co) = (0.5 * angle).sin_cos();
            let wall = CubePrimitive {
                pose: Some(Pose {
                    position: Some(Vector3 { x, y, z: 0.0 }),
                    orientation: Some(Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: s,
                        w: co,
                    }),
                }),
                size: Some(Vector3 {
                    x: 2.0 * c.wall_half_length_m,
                    y: c.wall_thickness_m,
                    z: 0.06,
                }),
                color: Some(Color {
                    a: 0.6,
                    ..color(0.5, 0.5, 0.55)
                }),
            };
            let mut e = entity("world", vec![wall], vec![], vec![]);
            e.id = "wall".into();
            entities.push(e);
        }
        let path: Vec<[f64; 2]> = path_xy.to_vec();
        let mut path_entity = entity(
            "world",
            vec![],
            vec![],
            vec![line(&path, 0.01, color(1.0, 0.6, 0.0))],
        );
        path_entity.id = "desired_path".into();
        entities.push(path_entity);
        SceneUpdate {
            deletions: vec![],
            entities,
        }
    }

    /// The contact at instant `r` (an arm with a wall): the contact point and an arrow of the
    /// wall's force, 5 cm per N, in the world frame; an empty entity out of contact, which clears
    /// the last one.
    pub(super) fn contact_update<const N: usize>(&self, r: &Record<N>) -> Option<SceneUpdate> {
        self.contact?;
        let h = &r.hidden;
        let (sec, nsec) = stamp(r.t_s);
        let mut e = SceneEntity {
            timestamp: Some(Timestamp::new(sec, nsec)),
            frame_id: "world".into(),
            id: "contact".into(),
            lifetime: None,
            frame_locked: false,
            ..Default::default()
        };
        if h.in_contact {
            let [px, py] = h.contact_point_m;
            let [fx, fy] = h.contact_force_n;
            const M_PER_N: f64 = 0.05;
            e.spheres = vec![ball(px, py, 0.07, color(0.9, 0.1, 0.6))];
            e.lines = vec![line(
                &[[px, py], [px + fx * M_PER_N, py + fy * M_PER_N]],
                0.03,
                color(0.9, 0.1, 0.6),
            )];
        }
        Some(SceneUpdate {
            deletions: vec![],
            entities: vec![e],
        })
    }
}

/// A message time as whole seconds and nanoseconds (0 for a negative or non-finite time).
fn stamp(t_s: f64) -> (u32, u32) {
    let ns = super::message::nanos(t_s);
    (
        (ns / 1_000_000_000).min(u64::from(u32::MAX)) as u32,
        (ns % 1_000_000_000) as u32,
    )
}

fn identity() -> Quaternion {
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    }
}

fn pose_at(x: f64, y: f64) -> Pose {
    Pose {
        position: Some(Vector3 { x, y, z: 0.0 }),
        orientation: Some(identity()),
    }
}

fn color(r: f64, g: f64, b: f64) -> Color {
    Color { r, g, b, a: 1.0 }
}

fn link_blue() -> Color {
    color(0.27, 0.51, 0.71)
}

fn ball(x: f64, y: f64, d: f64, c: Color) -> SpherePrimitive {
    SpherePrimitive {
        pose: Some(pose_at(x, y)),
        size: Some(Vector3 { x: d, y: d, z: d }),
        color: Some(c),
    }
}

fn cube(x: f64, y: f64, size: [f64; 3], c: Color) -> CubePrimitive {
    CubePrimitive {
        pose: Some(pose_at(x, y)),
        size: Some(Vector3 {
            x: size[0],
            y: size[1],
            z: size[2],
        }),
        color: Some(c),
    }
}

fn line(points: &[[f64; 2]], thickness: f64, c: Color) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose_at(0.0, 0.0)),
        thickness,
        scale_invariant: false,
        points: points
            .iter()
            .map(|p| Point3 {
                x: p[0],
                y: p[1],
                z: 0.0,
            })
            .collect(),
        color: Some(c),
        colors: vec![],
        indices: vec![],
    }
}

/// An entity locked to `frame` (its id), at t = 0, that stays until replaced.
fn entity(
    frame: &str,
    cubes: Vec<CubePrimitive>,
    spheres: Vec<SpherePrimitive>,
    lines: Vec<LinePrimitive>,
) -> SceneEntity {
    SceneEntity {
        timestamp: Some(Timestamp::new(0, 0)),
        frame_id: frame.into(),
        id: frame.into(),
        lifetime: None,
        frame_locked: true,
        cubes,
        spheres,
        lines,
        ..Default::default()
    }
}
