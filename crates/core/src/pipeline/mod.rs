//! Stages wired together. No math lives here: each step calls the module that owns it.

mod demo;

pub use demo::{demo, DemoOptions, DemoRun};
mod incremental;

pub use incremental::{
    canonical_cameras, incremental_projective, view_components, IncrementalOptions, IncrementalRun,
    IncrementalStep,
};
