//! Wall time per stage of the simulation, s (the `stages_s` of the report).

/// Wall seconds spent in each stage of the coupled step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Gas step (momentum predictor, pressure solve, correction).
    pub gas: f64,
    /// Mapping to the grid and interpolation back.
    pub coupling: f64,
    /// DEM collision steps.
    pub dem: f64,
}
