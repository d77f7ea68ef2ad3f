//! The simulation: the stages a scene needs, assembled from its case, and
//! advanced to its end time (`docs/model.md`, section Flow step).
//!
//! - [`Simulation`] owns the DEM system and, for a scene with `[gas]`, the
//!   gas stage [`Flow`] (a pure-DEM scene builds no grid).
//! - [`driver::run`] steps it to the end, calling the [`recorder::Recorder`]
//!   (ground truth in `truth.h5`) and every [`Observer`] (the instruments'
//!   emulators) at their own sample times.
//! - [`plots`] draws the run's own figures.

pub mod analysis;
pub mod analysis_plots;
pub mod analysis_truth;
pub mod cell_average;
pub mod driver;
pub mod flow;
pub mod plots;
pub mod recorder;
pub mod run_dir;
pub mod spectrum;
pub mod stages;
pub mod state;

pub use flow::{Flow, GasReport};
pub use recorder::Recorder;
pub use stages::StageTimes;

use crate::config::Case;
use crate::dem::particles::Particles;
use crate::dem::{self, DemSystem};
use crate::error::{InputError, NumericalError};
use anyhow::Result;
use std::path::Path;

/// What the time loop gives an observer at each of its samples.
pub struct SampleContext<'a> {
    /// Simulated time, s.
    pub time_s: f64,
    pub particles: &'a Particles,
    /// The particles' moisture (`docs/wet.md`); `None` in a dry scene.
    pub wetness: Option<&'a Wetness>,
}

/// The moisture an instrument can see, per particle in particle order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Wetness {
    /// Moisture content X_w = m_w / (m_p,0 + m_w) [4.16], kg/kg.
    pub x_w: Vec<f64>,
    /// Volume fraction of water in the wet particle,
    /// V_w / (V_p,0 + V_w) (V_w = m_w / rho_w), 0..1.
    pub water_volume_fraction: Vec<f64>,
}

impl Wetness {
    /// The wetness of a run's wet stage now.
    pub fn of(w: &crate::wet::Wet) -> Wetness {
        let m = &w.moisture;
        let rho_w = w.drops.rho.max(1.0);
        let water_volume_fraction = (0..m.len())
            .map(|i| {
                let vw = m.water[i].max(0.0) / rho_w;
                if vw > 0.0 {
                    vw / (m.dry_volume[i] + vw)
                } else {
                    0.0
                }
            })
            .collect();
        Wetness { x_w: w.x_w_all(), water_volume_fraction }
    }
}

/// Something sampled during the run (an instrument's emulator); its
/// sampled state goes into checkpoints.
pub trait Observer: crate::io::checkpoint::Checkpoint {
    /// Name of its output folder and report entry.
    fn name(&self) -> &str;
    /// Simulated time between samples, s (it is sampled at multiples of it).
    fn sample_interval_s(&self) -> f64;
    /// Record the state at one sample time.
    fn sample(&mut self, ctx: &SampleContext) -> Result<()>;
}

/// The stages of one scene.
pub struct Simulation {
    pub dem: DemSystem,
    /// The gas phase and its coupling; `None` for a pure-DEM scene.
    pub flow: Option<Flow>,
    /// The on-line bed analysis of `[analysis]`; `None` when the case has none.
    pub analysis: Option<analysis::Analysis>,
    /// Wet particles and droplets of `[wet]` (`docs/wet.md`); `None` for a dry scene.
    pub wet: Option<crate::wet::Wet>,
}

impl Simulation {
    /// Build the stages of a validated case; each stage checks what it needs
    /// (contact time against the step, grid, kernel footprint, placement).
    pub fn build(path: &Path, case: &Case) -> Result<Self, InputError> {
        let mut dem = dem::build(path, case)?;
        let wet = match &case.wet {
            Some(w) => Some(crate::wet::build::build(path, case, w, &mut dem)?),
            None => None,
        };
        let flow = match &case.gas {
            Some(g) => Some(Flow::build(path, case, g, &dem)?),
            None => None,
        };
        let k = flow.as_ref().map_or(1, |f| f.substeps);
        let analysis = match &case.analysis {
            Some(a) => Some(analysis::Analysis::build(path, case, a, flow.as_ref().map(|f| &f.gas), k)?),
            None => None,
        };
        Ok(Simulation { dem, flow, analysis, wet })
    }

    /// The stages whose state a checkpoint holds, in a fixed order:
    /// particles, then the optional stages exactly as the case built them
    /// (`docs/architecture.md`, Checkpoints). Adding a stage to
    /// [`Simulation`] means listing it here and in [`Self::stages_mut`].
    pub fn stages(&self) -> Vec<&dyn crate::io::checkpoint::Checkpoint> {
        let mut v: Vec<&dyn crate::io::checkpoint::Checkpoint> = vec![&self.dem];
        if let Some(f) = &self.flow {
            v.push(f);
        }
        if let Some(a) = &self.analysis {
            v.push(a);
        }
        if let Some(w) = &self.wet {
            v.push(w);
        }
        v
    }

    /// [`Self::stages`], mutable (to restore them).
    pub fn stages_mut(&mut self) -> Vec<&mut dyn crate::io::checkpoint::Checkpoint> {
        let mut v: Vec<&mut dyn crate::io::checkpoint::Checkpoint> = vec![&mut self.dem];
        if let Some(f) = self.flow.as_mut() {
            v.push(f);
        }
        if let Some(a) = self.analysis.as_mut() {
            v.push(a);
        }
        if let Some(w) = self.wet.as_mut() {
            v.push(w);
        }
        v
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.dem.time
    }

    /// Collision steps of one indivisible advance: a flow step with gas, else one.
    pub fn granularity(&self) -> u64 {
        self.flow.as_ref().map_or(1, |f| f.substeps)
    }

    /// Advance by `steps` collision steps (a multiple of [`Self::granularity`]).
    pub fn advance(&mut self, steps: u64) -> Result<(), NumericalError> {
        match self.flow.as_mut() {
            Some(f) => {
                let mut q = 0;
                while q < steps {
                    match self.wet.as_mut() {
                        Some(w) => f.flow_step_with(&mut self.dem, Some(w as &mut dyn crate::coupling::FlowHook))?,
                        None => f.flow_step(&mut self.dem)?,
                    };
                    q += f.substeps;
                    if let Some(a) = self.analysis.as_mut() {
                        a.after_step(&self.dem, Some(&f.gas));
                    }
                }
            }
            None => {
                for _ in 0..steps {
                    self.dem.step()?;
                    if let Some(w) = self.wet.as_mut() {
                        w.sample(&self.dem, self.dem.time);
                    }
                    if let Some(a) = self.analysis.as_mut() {
                        a.after_step(&self.dem, None);
                    }
                }
            }
        }
        Ok(())
    }
}

/// Mean particle height [4.19], m (0 without particles).
pub fn bed_height(d: &DemSystem) -> f64 {
    if d.p.is_empty() {
        return 0.0;
    }
    d.p.pos.iter().map(|x| x.z).sum::<f64>() / d.p.len() as f64
}
