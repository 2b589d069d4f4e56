//! Stages wired together. No math lives here: each step calls the module that owns it.

mod demo;

pub use demo::{demo, DemoOptions, DemoRun};
