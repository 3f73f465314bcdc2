//! One function per command: load and validate the input, check the outputs can be written,
//! call the library, print or write.
//!
//! Every command stops cleanly on SIGINT, SIGTERM or SIGHUP (logs finalised, nothing else
//! written) and every file it writes appears under its final name only once complete.

mod bench;
mod benchmark;
mod logs;
mod notebook;
mod outputs;
mod registry;
mod run;
mod sweeps;

pub use bench::*;
pub use benchmark::*;
pub use logs::*;
pub use notebook::*;
pub use outputs::*;
pub use registry::*;
pub use run::*;
pub use sweeps::*;
