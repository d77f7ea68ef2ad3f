//! Benchmarks as code (`spoutlab bench ...`, release build): each stage's
//! throughput on a case, measured per thread count, printed and optionally
//! written as JSON. Speed lives here and in `benches/`, never in `cargo test`.

pub mod coupled;
pub mod dem;
pub mod ect;
pub mod gas;
pub mod pept;
pub mod piv;
