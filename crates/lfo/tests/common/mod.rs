//! Code shared by the integration tests that need it (`mod common;`).

#![allow(dead_code)] // each test crate uses part of it

pub mod schemas;
pub mod strategies;
