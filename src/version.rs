//! Which build of armlab this is: its version, the git commit it was built from, the compiler,
//! target and profile (recorded by `build.rs`). Results that must be comparable (a benchmark's
//! shards) carry it.

use serde::{Deserialize, Serialize};

/// A build of armlab.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// The crate's version.
    pub armlab: String,
    /// The git commit of the source (`unknown` outside a repository).
    pub commit: String,
    /// True when the source had uncommitted changes to tracked files.
    pub dirty: bool,
    /// `rustc -V` of the compiler.
    pub rustc: String,
    /// The target triple.
    pub target: String,
    /// The cargo profile (`release`, `debug`).
    pub profile: String,
}

/// This build.
pub fn build() -> Build {
    Build {
        armlab: env!("CARGO_PKG_VERSION").into(),
        commit: env!("ARMLAB_GIT_COMMIT").into(),
        dirty: env!("ARMLAB_GIT_DIRTY") == "true",
        rustc: env!("ARMLAB_RUSTC").into(),
        target: env!("ARMLAB_TARGET").into(),
        profile: env!("ARMLAB_PROFILE").into(),
    }
}

impl std::fmt::Display for Build {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let short = &self.commit[..self.commit.len().min(12)];
        write!(
            f,
            "armlab {} ({}{}, {}, {}, {})",
            self.armlab,
            short,
            if self.dirty { "+changes" } else { "" },
            self.rustc,
            self.target,
            self.profile
        )
    }
}
