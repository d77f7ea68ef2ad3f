//! The PEPT analysis (docs/pept.md, Birmingham method and Post-processing):
//! LoRs -> locations ([`super::birmingham`]) -> track with field-of-view
//! exits removed, smoothing spline and 6-point regression velocities [5.1]
//! ([`super::post`]) -> Eulerian velocity maps and occupancy [6.7]
//! ([`super::maps`]). It works on any LoR file a camera could have written;
//! `pept locate` and `pept track` are its two halves on files.

use super::birmingham::{locate_all, prepare, LocateOpts, Located};
use super::locations::{read_locations, write_locations, write_track, write_velocities};
use super::lor::{read_lors, Lor, TimeUnit};
use super::maps::{occupancy, track_grids, VelocityMap};
use super::plots;
use super::post::{build_track, Track, TrackOpts};
use super::score::{score_locations, score_velocities, LocationScore, VelocityScore};
use super::track::read_truth;
use crate::io::atomic::write_atomic;
use crate::runtime::clock::{Elapsed, Stopwatch};
use crate::runtime::threads::with_pool;
use anyhow::Result;
use std::fmt;
use std::path::{Path, PathBuf};

/// Settings of the whole analysis.
#[derive(Debug, Clone, Default)]
pub struct AnalyseOpts {
    pub locate: LocateOpts,
    pub track: TrackOpts,
}

/// Locations and the track made from them.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub located: Located,
    pub track: Track,
    /// Time spent in the Birmingham method (after the lines are prepared).
    pub locate_time: Elapsed,
}

/// Locate the tracer in `lors` and build its track.
pub fn analyse(lors: &[Lor], o: &AnalyseOpts) -> Analysis {
    let lines = prepare(lors);
    let sw = Stopwatch::start();
    let located = locate_all(&lines, &o.locate);
    let locate_time = sw.elapsed();
    let track = build_track(&located.locations, &o.track);
    Analysis { located, track, locate_time }
}

impl Analysis {
    /// Write `locations.csv`, `track.csv` and `velocities.csv` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_locations(&dir.join("locations.csv"), &self.located.locations)?;
        write_track(&dir.join("track.csv"), &self.track)?;
        write_velocities(&dir.join("velocities.csv"), &self.track.velocities)
    }
}

/// A file with its time unit (used when its header does not name one).
#[derive(Debug, Clone)]
pub struct TimedFile {
    pub path: PathBuf,
    pub time_unit: TimeUnit,
}

/// `pept locate`: LoR file -> locations file.
#[derive(Debug, Clone)]
pub struct LocateJob {
    pub lors: TimedFile,
    pub out: PathBuf,
    pub opts: LocateOpts,
    /// Worker threads (results do not depend on them).
    pub threads: usize,
    /// True trajectory to score the locations against.
    pub truth: Option<TimedFile>,
}

/// What `pept locate` did.
#[derive(Debug, Clone)]
pub struct LocateSummary {
    pub lors: usize,
    pub located: Located,
    pub opts: LocateOpts,
    /// Line preparation and location.
    pub time: Elapsed,
    pub score: Option<LocationScore>,
    pub out: PathBuf,
}

/// Locate the tracer in a LoR file and write the locations.
pub fn locate_file(job: &LocateJob) -> Result<LocateSummary> {
    let data = read_lors(&job.lors.path, job.lors.time_unit)?;
    let truth = job.truth.as_ref().map(|f| read_truth(&f.path, f.time_unit)).transpose()?;
    let (located, time) = with_pool(job.threads, || {
        let sw = Stopwatch::start();
        let lines = prepare(&data);
        let located = locate_all(&lines, &job.opts);
        (located, sw.elapsed())
    })?;
    write_locations(&job.out, &located.locations)?;
    let score = truth.map(|tr| score_locations(&located.locations, &tr, false));
    Ok(LocateSummary { lors: data.len(), located, opts: job.opts, time, score, out: job.out.clone() })
}

impl fmt::Display for LocateSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let locs = &self.located.locations;
        let auto =
            self.located.auto.map(|a| format!(" (auto: good-line fraction {:.3}, sigma {:.2} mm)", a.good_fraction, a.sigma_m * 1e3)).unwrap_or_default();
        writeln!(
            f,
            "{} LoRs -> {} locations ({} valid) with sample {}, overlap {}, f_opt {:.3}{auto}",
            self.lors,
            locs.len(),
            locs.iter().filter(|l| l.valid).count(),
            self.opts.sample,
            self.opts.overlap,
            self.located.fopt
        )?;
        let n = locs.len() as f64;
        writeln!(
            f,
            "  locate: wall {:.1} ms, CPU {:.1} ms -> {:.0} locations/s, {:.0} locations/CPU-s",
            self.time.wall_s * 1e3,
            self.time.cpu_s * 1e3,
            n / self.time.wall_s,
            n / self.time.cpu_s
        )?;
        if let Some(s) = &self.score {
            writeln!(f, "{}", s.summary("all"))?;
        }
        write!(f, "wrote {}", self.out.display())
    }
}

/// `pept track`: locations file -> track, velocities, maps and plots in a folder.
#[derive(Debug, Clone)]
pub struct TrackJob {
    pub locations: TimedFile,
    pub out: PathBuf,
    pub opts: TrackOpts,
    /// Map cell size, m.
    pub cell: f64,
    /// Column axis (x, y) of the (r, z) map, m; default the mean tracer position.
    pub axis: Option<[f64; 2]>,
    /// True trajectory to score the velocities against.
    pub truth: Option<TimedFile>,
}

/// What `pept track` did.
#[derive(Debug, Clone)]
pub struct TrackSummary {
    pub locations: usize,
    pub track: Track,
    pub velocity: Option<VelocityScore>,
    pub out: PathBuf,
}

/// Post-process a locations file: track and velocities, (x, z) and (r, z)
/// maps with occupancy, plots, and the velocity score when a truth is given.
pub fn track_file(job: &TrackJob) -> Result<TrackSummary> {
    let locs = read_locations(&job.locations.path, job.locations.time_unit)?;
    let track = build_track(&locs, &job.opts);
    std::fs::create_dir_all(&job.out)?;
    write_track(&job.out.join("track.csv"), &track)?;
    write_velocities(&job.out.join("velocities.csv"), &track.velocities)?;
    let mut summary = TrackSummary { locations: locs.len(), track, velocity: None, out: job.out.clone() };
    let track = &summary.track;
    if track.points.is_empty() {
        return Ok(summary);
    }
    let (gxz, grz) = track_grids(&track.points, job.cell, job.axis);
    for (g, stem) in [(gxz, "map_xz"), (grz, "map_rz")] {
        let vm = VelocityMap::from_velocities(g, &track.velocities);
        let occ = occupancy(&g, &track.points);
        vm.write_csv(&job.out.join(format!("{stem}.csv")), Some(&occ), 1)?;
        plots::maps(&job.out, stem, "PEPT", &vm, Some(&occ), 1)?;
    }
    let truth = job.truth.as_ref().map(|f| read_truth(&f.path, f.time_unit)).transpose()?;
    plots::positions(&job.out, "positions", &locs, Some(track), truth.as_ref(), None)?;
    if let Some(tr) = truth {
        let vs = score_velocities(&track.velocities, &tr);
        write_atomic(&job.out.join("velocity_score.json"), serde_json::to_string_pretty(&vs)?.as_bytes())?;
        summary.velocity = Some(vs);
    }
    Ok(summary)
}

impl fmt::Display for TrackSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = &self.track;
        write!(
            f,
            "{} locations -> {} track points ({} rejected, {} removed at {} field-of-view exits), {} velocities; noise sigma x/y/z {:.3}/{:.3}/{:.3} mm",
            self.locations,
            t.points.len(),
            t.removed_invalid,
            t.removed_fov,
            t.exits,
            t.velocities.len(),
            t.sigma[0] * 1e3,
            t.sigma[1] * 1e3,
            t.sigma[2] * 1e3
        )?;
        if t.points.is_empty() {
            return Ok(());
        }
        if let Some(vs) = &self.velocity {
            write!(f, "\n{}", vs.summary())?;
        }
        write!(f, "\nwrote {}", self.out.display())
    }
}
