//! Movement primitives: phases and basis functions, trajectories and
//! demonstrations, dynamic movement primitives (DMPs), probabilistic movement
//! primitives (ProMPs) with their operators, trajectory distributions from
//! blending, the stochastic feedback controller that reproduces a ProMP, and
//! movements as one abstraction (`movement.rs`: rollout from a state, θ by
//! selection, sequences).
//! Nothing here knows about policy search.

pub mod basis;
pub mod controller;
pub mod demos;
pub mod dmp;
pub mod dmp_rhythmic;
pub mod movement;
pub mod promp;
pub mod promp_fit;
pub mod promp_ops;
pub mod trajdist;
pub mod trajectory;
