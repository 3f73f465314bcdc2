//! The one table of armlab's own topics and their fields: the writer encodes messages from it
//! and their protobuf schemas are built from it ([`super::proto`]), and the readers decode with
//! it, so a field's name, type, number and meaning are written once.

use crate::sim::Record;

/// What a field holds; it sets the encoding, the schema and the JSON form alike.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The time of the message, in s.
    Time,
    /// A number (a protobuf `double`, which holds NaN and ±∞ too). JSON has none of those: in a
    /// message's JSON form (the readers') a field holding one is left out and named in the
    /// `nonfinite` list.
    Number,
    /// An array of numbers, one per joint or task coordinate (in the JSON form left out whole,
    /// and named in `nonfinite`, if one of them is not finite).
    Vector,
    /// true or false.
    Bool,
    /// A string.
    Text,
    /// A list of strings (a protobuf `repeated string`).
    Names,
}

/// One value of a message, borrowed from it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value<'a> {
    /// A number.
    Number(f64),
    /// A vector.
    Vector(&'a [f64]),
    /// A flag.
    Bool(bool),
    /// A string.
    Text(&'a str),
    /// A list of strings.
    Names(&'a [&'static str]),
}

/// One field of a topic's messages, read from a message of type `M`.
pub struct Field<M> {
    /// The field name (protobuf and JSON alike).
    pub name: &'static str,
    /// What it holds.
    pub kind: Kind,
    /// Its meaning and unit, for the schema.
    pub doc: &'static str,
    /// Its value in a message.
    pub get: fn(&M) -> Value<'_>,
}

/// One of armlab's own topics.
pub struct Topic<M: 'static> {
    /// The topic name.
    pub topic: &'static str,
    /// The schema name.
    pub schema: &'static str,
    /// What a message holds.
    pub doc: &'static str,
    /// The fields, in the order they are written; field i (from 0) is protobuf field i + 1.
    pub fields: &'static [Field<M>],
}

/// An event as logged on `/events`.
#[derive(Clone, Debug, PartialEq)]
pub struct EventRow {
    /// Time, in s.
    pub t: f64,
    /// The kind (`attach_payload`, `diverged`, …).
    pub kind: &'static str,
    /// A one-line description.
    pub detail: String,
}

/// The fields every record topic starts with.
macro_rules! time_field {
    () => {
        Field {
            name: "t",
            kind: Kind::Time,
            doc: "time, in s",
            get: |r: &Record<N>| Value::Number(r.t_s),
        }
    };
}

/// A vector field of a record.
macro_rules! vector {
    ($name:literal, $doc:literal, |$r:ident| $e:expr) => {
        Field {
            name: $name,
            kind: Kind::Vector,
            doc: $doc,
            get: |$r: &Record<N>| Value::Vector($e.as_slice()),
        }
    };
}

/// A vector field of a record's hidden states, empty when the arm lacks its group.
macro_rules! hidden {
    ($name:literal, $doc:literal, $kind:ident, |$h:ident| $e:expr) => {
        Field {
            name: $name,
            kind: Kind::Vector,
            doc: $doc,
            get: |r: &Record<N>| {
                let $h = &r.hidden;
                Value::Vector(if $h.kinds.$kind { $e } else { &[] })
            },
        }
    };
}

/// The topics written once per logged control instant, in channel order.
pub struct RecordTopics<const N: usize>;

impl<const N: usize> RecordTopics<N> {
    /// `/arm/joint_state`.
    pub const JOINT_STATE: Topic<Record<N>> = Topic {
        topic: super::topics::JOINT_STATE,
        schema: "armlab.JointState",
        doc: "True joint state at a control instant",
        fields: &[
            time_field!(),
            vector!("q", "joint angles, in rad", |r| r.q),
            vector!("qd", "joint rates, in rad/s", |r| r.qd),
            vector!(
                "tau",
                "torque applied from t to the next instant, in N·m",
                |r| r.tau_applied
            ),
        ],
    };

    /// `/arm/cartesian`.
    pub const CARTESIAN: Topic<Record<N>> = Topic {
        topic: super::topics::CARTESIAN,
        schema: "armlab.Cartesian",
        doc: "Task-space state, desired state and error at a control instant",
        fields: &[
            time_field!(),
            vector!("x", "task position X, in m", |r| r.x),
            vector!("xd", "task velocity, in m/s", |r| r.xd),
            vector!("x_des", "desired position X_d, in m", |r| r.desired.x),
            vector!("xd_des", "desired velocity, in m/s", |r| r.desired.xd),
            vector!("xdd_des", "desired acceleration, in m/s²", |r| r
                .desired
                .xdd),
            vector!("e", "E = X_d − X, in m", |r| r.e),
            Field {
                name: "e_norm",
                kind: Kind::Number,
                doc: "‖E‖, in m",
                get: |r: &Record<N>| Value::Number(r.e_norm),
            },
        ],
    };

    /// `/controller`.
    pub const CONTROLLER: Topic<Record<N>> = Topic {
        topic: super::topics::CONTROLLER,
        schema: "armlab.Controller",
        doc: "The controller's signals at a control instant",
        fields: &[
            time_field!(),
            Field {
                name: "controller",
                kind: Kind::Text,
                doc: "controller name",
                get: |r: &Record<N>| Value::Text(r.controller.name()),
            },
            vector!("v", "training signal v, in m/s²", |r| r.cmd.v),
            vector!(
                "phi",
                "network output Φ, in the unit of where it enters",
                |r| r.cmd.phi
            ),
            vector!("u", "control input U, in m/s²", |r| r.cmd.u),
            vector!("f", "Cartesian force F, in N", |r| r.cmd.f),
            vector!(
                "tau_cmd",
                "commanded torque before delay and saturation, in N·m",
                |r| r.cmd.tau
            ),
            Field {
                name: "singular",
                kind: Kind::Bool,
                doc: "J near singular",
                get: |r: &Record<N>| Value::Bool(r.cmd.singular),
            },
            Field {
                name: "param_norm",
                kind: Kind::Number,
                doc: "Σ|w| of the online-adapted parameters (NN weights, or Slotine–Li's â), 0 for none",
                get: |r: &Record<N>| Value::Number(r.cmd.param_l1),
            },
            Field {
                name: "extra_names",
                kind: Kind::Names,
                doc: "the names of the controller's own extra signals (empty for none)",
                get: |r: &Record<N>| Value::Names(r.cmd.extra.name_slice()),
            },
            Field {
                name: "extra",
                kind: Kind::Vector,
                doc: "the controller's extra signals, in the order of extra_names, in their own units",
                get: |r: &Record<N>| Value::Vector(r.cmd.extra.values()),
            },
        ],
    };

    /// The three record topics, in channel order.
    pub fn all() -> [&'static Topic<Record<N>>; 3] {
        [&Self::JOINT_STATE, &Self::CARTESIAN, &Self::CONTROLLER]
    }

    /// `/arm/hidden`: the plant's states the controller's model does not have, in the logs of
    /// arms with structural effects only. A group the arm lacks is an empty array.
    pub const HIDDEN: Topic<Record<N>> = Topic {
        topic: super::topics::HIDDEN,
        schema: "armlab.Hidden",
        doc: "The true arm's states that the controller's rigid model does not have",
        fields: &[
            time_field!(),
            hidden!(
                "rotor_q",
                "rotor angles over the gear ratio, θ = θ_m / n, in rad (drives and armature)",
                rotors,
                |h| h.rotor_rad.as_slice()
            ),
            hidden!(
                "rotor_qd",
                "rotor rates over the gear ratio, in rad/s",
                rotors,
                |h| h.rotor_radps.as_slice()
            ),
            hidden!(
                "deflection",
                "each link's angle against its gear output (spring or dead band), in rad",
                deflections,
                |h| h.deflection_rad.as_slice()
            ),
            hidden!(
                "pendulum",
                "the pendulum's angle from the downward vertical and its rate, in rad and rad/s",
                pendulum,
                |h| h.pendulum.as_slice()
            ),
            hidden!(
                "contact_force",
                "the wall's force on the tool, in N (world frame; 0 out of contact)",
                contact,
                |h| h.contact_force_n.as_slice()
            ),
            hidden!(
                "contact_point",
                "where it acts, in m (out of contact: the tool ball's point nearest the wall)",
                contact,
                |h| h.contact_point_m.as_slice()
            ),
            hidden!(
                "penetration",
                "how deep the tool's ball is in the wall, in m",
                contact,
                |h| std::slice::from_ref(&h.penetration_m)
            ),
            Field {
                name: "in_contact",
                kind: Kind::Bool,
                doc: "the tool touches the wall",
                get: |r: &Record<N>| Value::Bool(r.hidden.in_contact),
            },
            hidden!(
                "segment_q",
                "the flexible links' inner joint angles, link by link, in rad",
                segments,
                |h| h.segments()
            ),
            hidden!(
                "bend",
                "each flexible link's tip off the line of its first segment, in m",
                segments,
                |h| h.bend_m.as_slice()
            ),
        ],
    };
}

/// The fields of `/arm/hidden` that an arm with these hidden states fills, in table order.
pub fn hidden_fields(kinds: &crate::plant::HiddenKinds) -> Vec<&'static str> {
    let mut out = Vec::new();
    let mut add = |on: bool, names: &[&'static str]| {
        if on {
            out.extend_from_slice(names)
        }
    };
    add(kinds.rotors, &["rotor_q", "rotor_qd"]);
    add(kinds.deflections, &["deflection"]);
    add(kinds.pendulum, &["pendulum"]);
    add(
        kinds.contact,
        &[
            "contact_force",
            "contact_point",
            "penetration",
            "in_contact",
        ],
    );
    add(kinds.segments, &["segment_q", "bend"]);
    out
}

/// `/events`.
pub const EVENTS: Topic<EventRow> = Topic {
    topic: super::topics::EVENTS,
    schema: "armlab.Event",
    doc: "Something that happened during the run",
    fields: &[
        Field {
            name: "t",
            kind: Kind::Time,
            doc: "time, in s",
            get: |e: &EventRow| Value::Number(e.t),
        },
        Field {
            name: "kind",
            kind: Kind::Text,
            doc: "what happened",
            get: |e: &EventRow| Value::Text(e.kind),
        },
        Field {
            name: "detail",
            kind: Kind::Text,
            doc: "a one-line description",
            get: |e: &EventRow| Value::Text(&e.detail),
        },
    ],
};
