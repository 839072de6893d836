//! # serra-server
//!
//! The HTTP API (axum), the job runner and the per-plant treatment records.
//! This crate lands with its own issue; until then it holds nothing, so that
//! the workspace has the shape of the design card and the other crates are
//! already built to be driven from here (plain serde data, cancellable and
//! observable long-running work).
