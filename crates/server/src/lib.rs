//! # serra-server
//!
//! The HTTP API (axum), the job runner and the per-plant treatment records.
//! The HTTP side lands with its own issue; what is here already is the job
//! itself ([`cell`]): one pallet surveyed, mapped, planned and treated
//! through the controller, cancellable and reporting events, which
//! `serra demo` runs on the simulated cell and the API will drive.

pub mod cell;
