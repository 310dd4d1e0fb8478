//! The scripted and reference rows of the paper's tables, and the teachers
//! learners start from: the AAPC + APF pursuit (`aapc`), what is possible at all (`reference`: the
//! oracle bound and the planner), the interceptor of nonlinear evaders
//! (`interceptor`) and the teachers' shortest paths round obstacles
//! (`roadmap`).

pub mod aapc;
pub mod interceptor;
pub mod reference;
pub mod roadmap;
