//! # serra-planner
//!
//! From a plant map to a plan: survey poses that cover a pallet
//! ([`survey`]), per-plant spray-under-leaf and fertiliser-dose visits
//! ([`spray`], [`fertilise`]), clearance against every other plant
//! ([`clearance`]), the visit order by move time ([`order`]), the
//! cycle-time estimate ([`estimate`]) and the plan document ([`plan`]).

pub mod clearance;
pub mod estimate;
pub mod fertilise;
pub mod order;
pub mod plan;
pub mod plant_map;
pub mod spray;
pub mod survey;
