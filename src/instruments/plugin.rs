//! Analyses written outside spoutlab, run and scored inside a run
//! (`docs/api.md`, "Your own analysis").
//!
//! Every instrument has three halves: its emulator records raw data from
//! the simulated truth, an analysis turns raw data into a measurement, and
//! the score compares the measurement with the truth. [`InstrumentKind`]
//! names the raw data and the measurement of one instrument; a user's
//! [`Analysis`] of that kind is handed the same raw data as the built-in
//! analysis, and its measurement is scored by the same functions, so its
//! metrics stand beside the built-in ones in `report.json` under
//! `instruments.<instrument>.analyses.<name>`.
//!
//! The kinds are `pept::outside::Pept`, `piv::outside::Piv` and
//! `ect::outside::Ect` (each beside the emulator that scores it).
//! Register analyses in an [`Analyses`] set and run the case with
//! [`crate::run::run_with`]; a whole new instrument (own emulator) is an
//! [`super::Instrument`] registered with [`Analyses::instrument`].

use super::Instrument;
use crate::config::Case;
use crate::error::InputError;
pub use crate::report::AnalysisMetrics;
use anyhow::Result;
use std::any::Any;
use std::collections::BTreeMap;
use std::path::Path;

/// The raw data and the measurement of one instrument.
pub trait InstrumentKind: Sized + 'static {
    /// The instrument's table name in a case (`[instruments.<NAME>]`).
    const NAME: &'static str;
    /// One unit of raw data as the emulator recorded it.
    type Raw<'a>;
    /// What an analysis makes of one `Raw`.
    type Measurement;
}

/// An analysis of an instrument's raw data, e.g. your own PIV correlation,
/// PEPT locator or ECT reconstruction.
pub trait Analysis<K: InstrumentKind>: Send {
    /// Its key in the report (letters, digits, `_`, `-`).
    fn name(&self) -> &str;
    /// Turn one unit of raw data into a measurement. An error stops the run
    /// with the analysis's name in the message.
    fn analyse(&mut self, raw: &K::Raw<'_>) -> Result<K::Measurement>;
}

/// Any closure `FnMut(&Raw) -> Result<Measurement>` with a name is an
/// analysis: `Named("mine", |raw: &PivPair| ...)`.
pub struct Named<F>(pub &'static str, pub F);

impl<K: InstrumentKind, F> Analysis<K> for Named<F>
where
    F: for<'a> FnMut(&K::Raw<'a>) -> Result<K::Measurement> + Send,
{
    fn name(&self) -> &str {
        self.0
    }
    fn analyse(&mut self, raw: &K::Raw<'_>) -> Result<K::Measurement> {
        (self.1)(raw)
    }
}

/// Builds an instrument of a user's kind from its case table
/// (`[instruments.<name>]`): the case file, the case, the table, and the
/// table's field name for errors.
pub type InstrumentFactory = Box<dyn Fn(&Path, &Case, &toml::Value, &str) -> Result<Box<dyn Instrument>, InputError> + Send + Sync>;

/// The analyses (and extra instruments) a run is given besides the
/// built-in ones.
#[derive(Default)]
pub struct Analyses {
    /// Per kind name: a `Vec<Box<dyn Analysis<K>>>` of that kind.
    slots: BTreeMap<&'static str, Box<dyn Any + Send>>,
    /// Analyses per kind name.
    counts: BTreeMap<&'static str, usize>,
    instruments: BTreeMap<String, InstrumentFactory>,
}

impl std::fmt::Debug for Analyses {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Analyses").field("analyses", &self.counts).field("instruments", &self.instrument_names()).finish()
    }
}

impl Analyses {
    pub fn new() -> Self {
        Self::default()
    }

    /// Add an analysis of kind `K`; its name must be new for that kind.
    pub fn add<K: InstrumentKind>(&mut self, a: impl Analysis<K> + 'static) -> Result<&mut Self> {
        let name = a.name().to_string();
        anyhow::ensure!(
            !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'),
            "analysis name `{name}`: use letters, digits, `_` or `-`"
        );
        let slot = self.slot::<K>();
        anyhow::ensure!(slot.iter().all(|x| x.name() != name), "a {} analysis named `{name}` is already registered", K::NAME);
        slot.push(Box::new(a));
        *self.counts.entry(K::NAME).or_default() += 1;
        Ok(self)
    }

    /// Register an instrument of a new kind, built from `[instruments.<name>]`.
    pub fn instrument(&mut self, name: &str, factory: InstrumentFactory) -> Result<&mut Self> {
        anyhow::ensure!(!crate::instruments::BUILT_IN.contains(&name), "`{name}` is a built-in instrument");
        anyhow::ensure!(self.instruments.insert(name.to_string(), factory).is_none(), "instrument `{name}` is already registered");
        Ok(self)
    }

    /// The analyses of kind `K`.
    pub fn of<K: InstrumentKind>(&mut self) -> &mut [Box<dyn Analysis<K>>] {
        self.slot::<K>()
    }

    /// Number of analyses per instrument name (kinds with none left out).
    pub fn counts(&self) -> &BTreeMap<&'static str, usize> {
        &self.counts
    }

    fn slot<K: InstrumentKind>(&mut self) -> &mut Vec<Box<dyn Analysis<K>>> {
        self.slots
            .entry(K::NAME)
            .or_insert_with(|| Box::new(Vec::<Box<dyn Analysis<K>>>::new()))
            .downcast_mut()
            .expect("one kind per instrument name: the slot of a name holds analyses of its kind")
    }

    pub(crate) fn factory(&self, name: &str) -> Option<&InstrumentFactory> {
        self.instruments.get(name)
    }

    /// Names of the registered instruments.
    pub fn instrument_names(&self) -> Vec<&str> {
        self.instruments.keys().map(String::as_str).collect()
    }
}

/// Run every analysis of kind `K` on `raw`, each one's measurement to
/// `keep` (analysis index, measurement).
pub(crate) fn run_each<K: InstrumentKind>(
    analyses: &mut [Box<dyn Analysis<K>>],
    raw: &K::Raw<'_>,
    mut keep: impl FnMut(usize, K::Measurement) -> Result<()>,
) -> Result<()> {
    for (i, a) in analyses.iter_mut().enumerate() {
        let m = a.analyse(raw).map_err(|e| anyhow::anyhow!("{} analysis `{}`: {e:#}", K::NAME, a.name()))?;
        keep(i, m)?;
    }
    Ok(())
}
