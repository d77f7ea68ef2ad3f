//! DIA (digital image analysis; docs/piv.md, "DIA"): the depth-averaged
//! volume fraction eps_3D of a pseudo-2D bed from camera frames, through
//! the normalised intensity eps_2D and the conversion [3.2]-[3.5], and the
//! solids flux [3.6]. It has no emulator of its own: the PIV camera
//! emulator records the frames and the PIV instrument scores DIA.
//!
//! - `analyse`: normalisation, conversion, A/B fit, bed-mass B, flux;
//! - `calibration`: calibration files and `spoutlab dia calibrate`;
//! - `cli`: the `dia` subcommands.

pub mod analyse;
pub mod calibration;
pub mod cli;
