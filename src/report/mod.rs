//! Files a person reads: atomic writes, output folders, CSV tables of
//! parameter vectors, the run manifest, a power run folder read back, and the
//! tables of a method comparison and of the satellite study. Pictures are
//! [`crate::plot`]'s.

pub mod acceptance;
pub mod certificate;
pub mod certificates;
pub mod compare;
pub mod compare_folder;
pub mod compare_merge;
pub mod csv;
pub mod design;
pub mod design_ablation;
pub mod diagnose;
pub mod files;
pub mod manifest;
pub mod power;
pub mod r1_ablation;
pub mod radium;
pub mod samplers;
pub mod satellite;
pub mod storm;

pub use files::{OutDir, write_atomic};
