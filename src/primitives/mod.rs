//! Movement primitives: phases and basis functions, trajectories and
//! demonstrations, dynamic movement primitives (DMPs), probabilistic movement
//! primitives (ProMPs) with their operators, trajectory distributions from
//! blending, and the stochastic feedback controller that reproduces a ProMP.
//! Nothing here knows about policy search.

pub mod basis;
pub mod controller;
pub mod demos;
pub mod dmp;
pub mod dmp_rhythmic;
pub mod promp;
pub mod promp_fit;
pub mod promp_ops;
pub mod trajdist;
pub mod trajectory;
