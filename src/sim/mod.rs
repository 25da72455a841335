//! Simulation: robots from URDF (kinematics) and rapier3d worlds for the tasks.
//! Glam and other foreign math types stay inside `physics.rs`, the one boundary file.
//! Nothing here knows about learners.

pub mod hockey;
pub mod physics;
pub mod planner;
pub mod robot;
pub mod string;
pub mod tetherball;
