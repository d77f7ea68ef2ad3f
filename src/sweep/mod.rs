//! Error-versus-run-time sweeps (`spoutlab sweep ...`): one command per
//! trade-off a user must choose (the DEM collision step, the fluidization
//! curve of the coupled model), each writing a table (CSV/JSON) and plots.

pub mod dem_step;
pub mod ect;
pub mod fluidization;
pub mod pept;
pub mod piv;
