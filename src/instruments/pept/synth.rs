//! Synthetic LoR files from an analytic tracer path (`spoutlab pept
//! synth`; docs/pept.md, Emulator): the path is sampled every 0.1 ms, the
//! emulator turns it into LoRs with a camera centred on the origin (camera
//! frame: y between the heads), and the lines, the truth (sampled every
//! 1 ms), the kind of each line and the settings are written as
//! `PREFIX_lors.csv`, `PREFIX_truth.csv`, `PREFIX_kind.csv`, `PREFIX_meta.json`.

use super::camera::{load_camera, Camera};
use super::emulate::{activity_for_rate, emulate, EmuParams, LorKind};
use super::lor::{write_lors_headed, Lor, TimeUnit};
use super::track::AnalyticPath;
use crate::error::InputError;
use crate::io::atomic::write_atomic;
use anyhow::Result;
use std::fmt;
use std::path::{Path, PathBuf};

/// What `pept synth` makes.
#[derive(Debug, Clone)]
pub struct SynthJob {
    /// The tracer's path and its name in the meta file.
    pub path: AnalyticPath,
    pub path_name: String,
    pub duration_s: f64,
    /// Output prefix: `PREFIX_lors.csv` etc. beside it.
    pub out: PathBuf,
    /// Recorded LoRs per second at the path's start; sets the activity when given.
    pub rate: Option<f64>,
    /// Emulator settings (its `activity_mbq` is replaced when `rate` is given).
    pub params: EmuParams,
    /// Camera definition name or path.
    pub camera: String,
    /// Hit blur FWHM replacing the camera's, mm.
    pub fwhm_mm: Option<f64>,
    /// Time unit of the LoR file.
    pub time_unit: TimeUnit,
}

/// What `pept synth` wrote.
#[derive(Debug, Clone)]
pub struct SynthSummary {
    pub lors: usize,
    pub random: usize,
    pub scattered: usize,
    pub duration_s: f64,
    pub activity_mbq: f64,
    pub files: [PathBuf; 4],
}

impl fmt::Display for SynthSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let pct = |k: usize| 100.0 * k as f64 / self.lors.max(1) as f64;
        write!(
            f,
            "wrote {} ({} LoRs over {} s, {:.1}% random, {:.1}% scattered, activity {:.3} MBq), {}, {}, {}",
            self.files[0].display(),
            self.lors,
            self.duration_s,
            pct(self.random),
            pct(self.scattered),
            self.activity_mbq,
            self.files[1].display(),
            self.files[2].display(),
            self.files[3].display()
        )
    }
}

/// Emulate the job's path and write its four files.
pub fn synth(job: &SynthJob) -> Result<SynthSummary> {
    if !(job.duration_s > 0.0 && job.duration_s.is_finite()) {
        return Err(InputError::arg("--duration-s", "must be positive").into());
    }
    let mut def = load_camera(&job.camera, None, "--camera")?;
    if let Some(f) = job.fwhm_mm {
        def.resolution_fwhm_mm = f;
        def.validate(Path::new(crate::error::COMMAND_LINE))?;
    }
    let cam = Camera::centred(def, [0.0; 3]);
    let traj = job.path.sample(job.duration_s, 1e-4);
    let mut ep = job.params.clone();
    if let Some(r) = job.rate {
        ep.activity_mbq = activity_for_rate(&cam, traj.pos[0], r);
    }
    let em = emulate(&traj, &cam, &ep);
    let name = job.out.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "pept".into());
    let with = |suffix: &str| job.out.with_file_name(format!("{name}_{suffix}"));
    let files = [with("lors.csv"), with("truth.csv"), with("kind.csv"), with("meta.json")];
    match job.time_unit {
        TimeUnit::Ms | TimeUnit::Auto => write_lors_headed(&files[0], &em.lors, TimeUnit::Ms.column())?,
        TimeUnit::S => {
            // the writer prints t x 1e3: times scaled by 1e-3 come out in s
            let in_s: Vec<Lor> = em.lors.iter().map(|l| Lor { t: l.t * 1e-3, ..*l }).collect();
            write_lors_headed(&files[0], &in_s, TimeUnit::S.column())?
        }
    }
    job.path.sample(job.duration_s, 1e-3).write_csv(&files[1])?;
    em.write_kinds(&files[2])?;
    let (random, scattered) = (em.count(LorKind::Random), em.count(LorKind::Scattered));
    let meta = serde_json::json!({
        "path": job.path_name, "duration_s": job.duration_s, "camera": cam.def, "emulator": ep,
        "frame": "camera frame in mm: origin at the centre of the field of view, y between the heads (head 1 at -separation/2)",
        "lors": em.lors.len(), "random": random, "scattered": scattered, "decays": em.decays, "time_unit": format!("{:?}", job.time_unit),
    });
    write_atomic(&files[3], serde_json::to_string_pretty(&meta)?.as_bytes())?;
    Ok(SynthSummary { lors: em.lors.len(), random, scattered, duration_s: job.duration_s, activity_mbq: ep.activity_mbq, files })
}
