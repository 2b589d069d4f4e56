//! Seeded synthetic scenes, one generator per experiment protocol.
