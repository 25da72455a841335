//! Policy-search learners behind one `Learner` trait: REPS and its variants,
//! and the baselines (CrKR, RWR, CMA-ES).

pub mod cmaes;
pub mod crkr;
pub mod reps;
pub mod rwr;
pub mod samples;
