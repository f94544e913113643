//! Code shared by the integration tests that need it (`mod common;`).

pub mod strategies;
