//! # serra-planner
//!
//! From a plant map to a plan: survey poses that cover a pallet
//! ([`survey`]), per-plant spray-under-leaf and fertiliser-dose visits
//! ([`spray`], [`fertilise`]), clearance against every other plant
//! ([`clearance`]), the visit order by move time ([`order`], with the move
//! time from [`timer`]), the cycle-time estimate ([`estimate`]), the plan
//! document ([`plan`]) and its picture ([`plot`]). Parameters: [`params`].

pub mod clearance;
pub mod estimate;
pub mod fertilise;
pub mod order;
pub mod params;
pub mod plan;
pub mod plant_map;
pub mod plot;
pub mod spray;
pub mod survey;
pub mod synthetic;
pub mod timer;
pub mod visit;

pub use params::{PlanParams, Task};
pub use plan::{plan, Plan, PlanError, PlanInput};
