//! Case files: the TOML schema ([`case`]), reading with overrides ([`load`])
//! and validation with derived quantities ([`validate`]).

pub mod case;
pub mod load;
pub mod validate;

pub use case::Case;
pub use load::{load_case, parse_case};
