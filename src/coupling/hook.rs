//! A stage that exchanges with the gas inside a flow step besides the
//! particles (droplets, `docs/wet.md`): it adds its volume to the porosity,
//! its drag to the gas sink, and moves after the particles.

use super::Coupling;
use crate::dem::DemSystem;
use crate::error::NumericalError;
use crate::gas::GasSystem;

/// Calls a flow step makes into such a stage, in this order.
pub trait FlowHook {
    /// Before the particles are mapped: fill `coupling.extra_volume`
    /// (m^3 per cell) with the stage's volume at the start of the step.
    fn before_map(&mut self, gas: &mut GasSystem, coupling: &mut Coupling);
    /// After the particles' sink is on the faces: add the stage's drag sink
    /// (the gas fields are those at the start of the step).
    fn add_sink(&mut self, gas: &mut GasSystem);
    /// After the gas step and the particles' sub-steps: move the stage
    /// through the new gas over dt_flow and exchange with the particles.
    fn after_step(&mut self, gas: &mut GasSystem, coupling: &Coupling, dem: &mut DemSystem) -> Result<(), NumericalError>;
}
