//! A controller's named extra signals: scalars of its own (an estimate, a gain, a switching
//! state) that it adds to its [`Command`](super::Command) at a control instant, beside the paper's
//! u, f, Φ and v. The runner hands them to the sinks with the rest of the record; the MCAP log
//! writes them on `/controller` (`extra_names`, `extra`), and `armlab plot` draws them.
//!
//! They are a fixed-size value (no allocation in the closed loop, and `Command` stays `Copy`):
//! at most [`MAX_SIGNALS`] names, each a `&'static str` of ASCII letters, digits and `_`.
//!
//! ```
//! use armlab::arm::VecN;
//! use armlab::control::Command;
//! let cmd = Command::torque(VecN::<2>::new(1.0, 2.0))
//!     .with_signal("gain", 3.5)
//!     .with_signal("estimate_kg", 0.2);
//! assert_eq!(cmd.extra.get("gain"), Some(3.5));
//! assert_eq!(cmd.extra.names().collect::<Vec<_>>(), ["gain", "estimate_kg"]);
//! assert_eq!(cmd.extra.problem(), None);
//! ```

/// How many extra signals one command may carry.
pub const MAX_SIGNALS: usize = 8;

/// A command's named extra signals, in the order they were first set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signals {
    names: [&'static str; MAX_SIGNALS],
    values: [f64; MAX_SIGNALS],
    len: usize,
    /// The first name refused (too many signals, or not a valid name), reported by
    /// [`Signals::problem`].
    refused: Option<&'static str>,
}

impl Default for Signals {
    fn default() -> Self {
        Self::NONE
    }
}

impl Signals {
    /// No extra signals.
    pub const NONE: Self = Self {
        names: [""; MAX_SIGNALS],
        values: [0.0; MAX_SIGNALS],
        len: 0,
        refused: None,
    };

    /// Set signal `name` to `value` (replacing its value if set already). A name that is not
    /// ASCII letters, digits and `_`, or one past [`MAX_SIGNALS`], is not kept, and the run that
    /// logs this command ends with [`Signals::problem`]'s message.
    pub fn set(&mut self, name: &'static str, value: f64) {
        if let Some(i) = self.names[..self.len].iter().position(|n| *n == name) {
            self.values[i] = value;
        } else if !valid_name(name) || self.len == MAX_SIGNALS {
            self.refused.get_or_insert(name);
        } else {
            self.names[self.len] = name;
            self.values[self.len] = value;
            self.len += 1;
        }
    }

    /// The value of signal `name`, if set.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.iter().find(|(n, _)| *n == name).map(|(_, v)| v)
    }

    /// The signals' names, in order.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.names[..self.len].iter().copied()
    }

    /// The signals' names as a slice, in order.
    pub fn name_slice(&self) -> &[&'static str] {
        &self.names[..self.len]
    }

    /// The signals' values, in the order of their names.
    pub fn values(&self) -> &[f64] {
        &self.values[..self.len]
    }

    /// Each signal as (name, value), in order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, f64)> + '_ {
        self.names().zip(self.values().iter().copied())
    }

    /// How many signals are set.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when none is set.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether `name` may name a signal: non-empty ASCII letters, digits and `_`.
    pub fn valid_name(name: &str) -> bool {
        valid_name(name)
    }

    /// Why a name was refused, if one was: the run ends with this message.
    pub fn problem(&self) -> Option<String> {
        self.refused.map(|name| {
            if valid_name(name) {
                format!(
                    "the controller set more than {MAX_SIGNALS} extra signals (`{name}` is one too many)"
                )
            } else {
                format!(
                    "the controller's extra signal name {name:?} is not ASCII letters, digits and `_`"
                )
            }
        })
    }
}

/// A signal name: non-empty ASCII letters, digits and `_` (so that names join with `,` in the
/// log).
fn valid_name(name: &str) -> bool {
    !name.is_empty() && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_')
}
