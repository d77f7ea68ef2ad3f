//! The process's execution environment: worker threads ([`threads`]),
//! clocks for stage timings ([`clock`]), and the limits every request is
//! checked against before it starts ([`limits`]).

pub mod clock;
pub mod limits;
pub mod threads;
