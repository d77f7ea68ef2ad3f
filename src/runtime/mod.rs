//! The process's execution environment: worker threads ([`threads`]) and
//! clocks for stage timings ([`clock`]).

pub mod clock;
pub mod threads;
