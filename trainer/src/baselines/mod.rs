//! The scripted and reference rows of the paper's tables: Apollonius
//! dominance regions (`apollonius`), the AAPC + APF pursuit (`aapc`) and
//! what is possible at all (`reference`: the oracle bound and the planner).

pub mod aapc;
pub mod apollonius;
pub mod reference;
