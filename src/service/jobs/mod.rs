//! The jobs: the queue in the database (`queue`), the workers that claim and run shards
//! (`worker`, `solver_pool`, `signals`), and the kinds of job behind one interface
//! (`kinds`).

pub(crate) mod kinds;
pub mod queue;
pub mod signals;
pub mod solver_pool;
pub mod worker;
