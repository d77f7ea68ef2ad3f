//! The process's execution environment: worker threads ([`threads`]),
//! clocks for stage timings ([`clock`]), the limits every request is
//! checked against before it starts ([`limits`]), and the stop signals a
//! run answers ([`signals`]).

pub mod clock;
pub mod limits;
pub mod signals;
pub mod threads;
