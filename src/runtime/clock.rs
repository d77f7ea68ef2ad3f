//! Wall and CPU clocks for stage timings and benchmarks. CPU time is the
//! process's (all threads, user + system) from the `cpu-time` crate
//! (`CLOCK_PROCESS_CPUTIME_ID`, nanosecond resolution).

use cpu_time::ProcessTime;
use std::time::Instant;

/// CPU time of the process since it started, s (NaN where unavailable).
pub fn process_cpu_s() -> f64 {
    ProcessTime::try_now().map(|t| t.as_duration().as_secs_f64()).unwrap_or(f64::NAN)
}

/// A wall and a CPU clock started together.
#[derive(Debug, Clone, Copy)]
pub struct Stopwatch {
    wall: Instant,
    cpu: f64,
}

/// Wall and CPU seconds of one measured interval.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Elapsed {
    pub wall_s: f64,
    pub cpu_s: f64,
}

impl Stopwatch {
    pub fn start() -> Self {
        Stopwatch { wall: Instant::now(), cpu: process_cpu_s() }
    }

    /// Time since the start.
    pub fn elapsed(&self) -> Elapsed {
        Elapsed { wall_s: self.wall.elapsed().as_secs_f64(), cpu_s: process_cpu_s() - self.cpu }
    }

    /// Time since the start, and restart.
    pub fn lap(&mut self) -> Elapsed {
        let e = self.elapsed();
        *self = Stopwatch::start();
        e
    }
}

impl std::ops::AddAssign for Elapsed {
    fn add_assign(&mut self, o: Elapsed) {
        self.wall_s += o.wall_s;
        self.cpu_s += o.cpu_s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_clock_advances_with_work() {
        let sw = Stopwatch::start();
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(i);
        }
        std::hint::black_box(x);
        let e = sw.elapsed();
        assert!(e.cpu_s > 0.0 && e.wall_s > 0.0, "{e:?}");
    }
}
