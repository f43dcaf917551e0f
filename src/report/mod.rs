//! Files a person reads: atomic writes, output folders, CSV tables of
//! parameter vectors, the run manifest, a power run folder read back.

pub mod behaviour;
pub mod csv;
pub mod files;
pub mod manifest;
pub mod power;
pub mod radium;

pub use files::{OutDir, write_atomic};
