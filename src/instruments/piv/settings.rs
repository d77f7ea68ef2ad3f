//! Settings of the multi-pass PIV analysis (docs/piv.md, "Analysis") and
//! their checks.
//!
//! Pass schedule for `passes` = P and final window w: pass 1 uses a 2w
//! window (when it fits in the image), passes 2..P use w.

use super::interp::Interp;
use thiserror::Error;

/// Analysis settings; [`Settings::default`] is the `piv analyze` default.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Final interrogation window, px (square).
    pub window: usize,
    /// Window overlap fraction in [0, 0.95).
    pub overlap: f64,
    /// Number of passes (1..10).
    pub passes: usize,
    /// First-pass window, px (default 2 x window, capped by the image).
    pub first_window: Option<usize>,
    /// Deformation: true = symmetric image deformation, false = integer
    /// window offset only.
    pub deform: bool,
    /// Interpolation of the last pass's deformation.
    pub interp: Interp,
    /// Normalised median test threshold (dimensionless) and noise level
    /// eps, px (Westerweel & Scarano 2005).
    pub median_threshold: f64,
    pub median_eps: f64,
    /// Add the residual to the predictor averaged over the window (true)
    /// instead of the predictor at the window centre (false).
    pub window_mean_predictor: bool,
    /// Smooth the predictor with a separable [1 2 1]/4 filter before
    /// deforming (suppresses the grid-scale noise feedback of iterative
    /// deformation, Scarano 2002).
    pub smooth_predictor: bool,
    /// Interpolation for the deformation of the intermediate passes (all
    /// but the last); None = `interp`. Their error only enters the
    /// predictor, whose residual the last pass measures with `interp`.
    pub interp_intermediate: Option<Interp>,
    /// Intermediate passes (all but the last) with an integer window offset
    /// instead of image deformation (only the last pass deforms).
    pub offset_intermediate: bool,
    /// Deformed and offset passes: direct spatial correlation around lag 0
    /// with an FFT fallback (`correlate::direct_peak`); false = FFT in every
    /// such pass (the refinement of a binned first pass, `first_refine`, is
    /// a direct correlation either way).
    pub direct: bool,
    /// First pass on frames binned `first_bin` x `first_bin` (1 = off):
    /// the same windows (px) at 1/first_bin the resolution, so its FFTs
    /// are first_bin^2 smaller; with `first_refine` the binned FFT only
    /// locates the peak and the first pass's value comes from a
    /// full-resolution direct correlation around it. Ignored when the
    /// first window or step is not a multiple of it.
    pub first_bin: usize,
    /// Windows whose grey-level standard deviation in either frame is
    /// below this (grey levels) hold no particle image and are flagged
    /// like empty ones (`signal.rs`); 0 = off.
    pub min_window_std: f64,
    /// With `first_bin` > 1: refine the binned first pass at full
    /// resolution (window offset by its rounded field, direct correlation).
    /// false = the binned estimate is the first pass.
    pub first_refine: bool,
    /// Sub-pixel fit of the overlap-corrected correlation (each value
    /// divided by the overlap fraction of its lag, see
    /// `correlate::gauss3_overlap`): removes the ~8% bias toward zero of a
    /// single pass of 32 px windows.
    pub unbias: bool,
    /// With `first_refine`: the binned first pass runs on every
    /// `first_locate_stride`-th window of the first-pass grid in x and y
    /// (1 = all); its field, interpolated, only sets the integer offsets
    /// of the full-resolution refinement, which runs at every window.
    pub first_locate_stride: usize,
    /// Deformed passes: the direct correlation's climb compares each lag
    /// with its four edge neighbours only (5 lags per step; the Gaussian
    /// fit uses those four anyway). false = the 3 x 3 neighbourhood.
    pub direct_plus: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            window: 32,
            overlap: 0.5,
            passes: 3,
            first_window: None,
            deform: true,
            interp: Interp::Quintic,
            median_threshold: 2.0,
            median_eps: 0.1,
            window_mean_predictor: false,
            smooth_predictor: true,
            interp_intermediate: Some(Interp::Cubic),
            direct: true,
            offset_intermediate: false,
            min_window_std: 0.0,
            first_bin: 2,
            first_refine: true,
            unbias: false,
            first_locate_stride: 2,
            direct_plus: true,
        }
    }
}

/// Settings that cannot run on a frame of the given size.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SettingsError {
    #[error("window {0} px is below 4")]
    WindowTooSmall(usize),
    #[error("window {window} px does not fit in the {w} x {h} px image")]
    WindowTooLarge { window: usize, w: usize, h: usize },
    #[error("overlap {0} must be in [0, 0.95)")]
    Overlap(f64),
    #[error("passes {0} must be 1..10")]
    Passes(usize),
}

impl Settings {
    /// Window size of each pass on a w x h px frame.
    pub fn schedule(&self, w: usize, h: usize) -> Vec<usize> {
        let fw = self.first_window.unwrap_or(2 * self.window).min(w.min(h)).max(self.window);
        (0..self.passes.max(1)).map(|p| if p == 0 && self.passes > 1 { fw } else { self.window }).collect()
    }

    /// Whether the settings can run on a w x h px frame.
    pub fn check(&self, w: usize, h: usize) -> Result<(), SettingsError> {
        if self.window < 4 {
            return Err(SettingsError::WindowTooSmall(self.window));
        }
        if self.window > w || self.window > h {
            return Err(SettingsError::WindowTooLarge { window: self.window, w, h });
        }
        if !(0.0..0.95).contains(&self.overlap) {
            return Err(SettingsError::Overlap(self.overlap));
        }
        if self.passes == 0 || self.passes > 10 {
            return Err(SettingsError::Passes(self.passes));
        }
        Ok(())
    }

    /// Interpolation of pass `p` of `n` passes.
    pub fn interp_of(&self, p: usize, n: usize) -> Interp {
        if p + 1 == n {
            self.interp
        } else {
            self.interp_intermediate.unwrap_or(self.interp)
        }
    }

    /// Whether pass `p` (> 0) of `n` deforms the frames (else: integer offsets).
    pub fn deforms(&self, p: usize, n: usize) -> bool {
        self.deform && !(self.offset_intermediate && p + 1 != n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_and_checks() {
        let s = Settings::default();
        assert_eq!(s.schedule(1280, 608), vec![64, 32, 32]);
        assert_eq!(Settings { passes: 1, ..s.clone() }.schedule(1280, 608), vec![32]);
        // the first window is capped by the image
        assert_eq!(s.schedule(48, 40), vec![40, 32, 32]);
        assert_eq!(Settings { window: 2, ..s.clone() }.check(64, 64), Err(SettingsError::WindowTooSmall(2)));
        assert_eq!(s.check(20, 64).unwrap_err().to_string(), "window 32 px does not fit in the 20 x 64 px image");
        assert!(Settings { overlap: 0.95, ..s.clone() }.check(64, 64).is_err());
        assert!(Settings { passes: 11, ..s.clone() }.check(64, 64).is_err());
        assert_eq!((s.interp_of(0, 3), s.interp_of(2, 3)), (Interp::Cubic, Interp::Quintic));
        assert!(!Settings { offset_intermediate: true, ..s.clone() }.deforms(1, 3));
        assert!(Settings { offset_intermediate: true, ..s }.deforms(2, 3));
    }
}
