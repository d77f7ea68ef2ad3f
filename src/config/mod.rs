//! Case files: the TOML schema ([`case`], [`gas`]), reading with overrides
//! ([`load`]) the schema's own validation ([`validate`]) and the resource
//! estimates checked before anything is allocated ([`resources`]). Nothing here
//! knows the physics: what needs a contact law, a grid or a kernel is checked
//! by that module when the scene is built (`sim::Scene::build`).

pub mod analysis;
pub mod case;
pub mod gas;
pub mod load;
pub mod resources;
pub mod validate;
pub mod wet;

pub use case::{diameter_bounds, domain_bounds, Case};
pub use load::{load_case, parse_case};
