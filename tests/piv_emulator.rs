//! PIV emulator ground truth against known-motion phantoms (docs/piv.md,
//! "Ground truth"): a random bed of opaque 3 mm beads (21 px images) rendered,
//! then rendered again after a rigid shift or a rigid rotation, where the
//! displacement of every bead, hence of every visible pixel, is known
//! exactly. Also the low-signal window flag (particle-free windows).

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use spoutlab::instruments::piv::analyse::analyse;
use spoutlab::instruments::piv::camera::CameraDef;
use spoutlab::instruments::piv::emulate::{expose, render, Bead, RenderMode};
use spoutlab::instruments::piv::grid::Grid;
use spoutlab::instruments::piv::settings::Settings;
use spoutlab::instruments::piv::truth::{ia_truth, Frame};

const M: f64 = 6988.5; // px/m, the quickstart camera's

fn camera(w: usize, h: usize) -> CameraDef {
    CameraDef {
        name: "test".into(),
        width_px: w,
        height_px: h,
        bits: 12,
        frame_rate_hz: 625.0,
        exposure_s: 4e-4,
        magnification_px_per_m: M,
        fov_origin_m: [0.0, 0.0],
        front_brightness: 0.85,
        back_brightness: 0.35,
        illumination_gradient: [0.1, -0.15],
        vignetting: 0.12,
        background: 0.01,
        read_noise_dn: 3.0,
        gain_e_per_dn: 4.0,
    }
}

const DEPTH: f64 = 0.01;

/// Non-overlapping 3 mm beads, random sequential addition in
/// [0, xmax] x [0, DEPTH] x [zmin, zmax] (m), `tries` attempts.
fn bed(xmax: f64, zmin: f64, zmax: f64, tries: usize, seed: u64) -> Vec<Bead> {
    let r = 1.5e-3;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut out: Vec<Bead> = Vec::new();
    for _ in 0..tries {
        let p = [rng.random_range(r..xmax - r), rng.random_range(r..DEPTH - r), rng.random_range(zmin + r..zmax - r)];
        if out.iter().all(|b| (b.x - p[0]).powi(2) + (b.y - p[1]).powi(2) + (b.z - p[2]).powi(2) >= 4.0 * r * r) {
            out.push(Bead { x: p[0], y: p[1], z: p[2], r, vel: [0.0; 3], index: out.len() as u32, shade: 1.0 });
        }
    }
    out
}

/// Image-axis displacement (px) of a bead at image position p under the
/// motion, and the moved bead.
fn moved(cam: &CameraDef, b: &Bead, f: &dyn Fn([f64; 2]) -> [f64; 2]) -> ([f64; 2], Bead) {
    let (px, py) = cam.project(b.x, b.z);
    let q = f([px, py]);
    let d = [q[0] - px, q[1] - py];
    (d, Bead { x: b.x + d[0] / M, z: b.z - d[1] / M, ..*b })
}

/// The emulator's truth per IA and the exact visible truth.
struct PhantomTruth {
    vis: Vec<[f64; 2]>,
    exact: Vec<[f64; 2]>,
    bulk: Vec<[f64; 2]>,
    spread: Vec<f64>,
    eps: Vec<f64>,
}

/// Renders A and B = motion(A), returns the emulator's truth and the
/// exact pixel-weighted truth computed here from the motion formula.
fn phantom(f: &dyn Fn([f64; 2]) -> [f64; 2]) -> PhantomTruth {
    let cam = camera(192, 256);
    let a = bed(192.0 / M, 0.0, 256.0 / M, 20000, 7);
    assert!(a.len() > 150, "phantom bed too sparse: {}", a.len());
    let (disp, b): (Vec<[f64; 2]>, Vec<Bead>) = a.iter().map(|bd| moved(&cam, bd, f)).unzip();
    let ids: Vec<u32> = (0..a.len() as u32).map(|k| 1000 + 3 * k).collect();
    let ra = render(&cam, &a, DEPTH, RenderMode::Occlusion, 1);
    let rb = render(&cam, &b, DEPTH, RenderMode::Occlusion, 1);
    let g = Grid::new(cam.width_px, cam.height_px, 32, 0.5);
    // B listed in reverse order: the truth must match beads by id, not by index
    let b_rev: Vec<Bead> = b.iter().rev().enumerate().map(|(k, bd)| Bead { index: k as u32, ..*bd }).collect();
    let ids_rev: Vec<u32> = ids.iter().rev().copied().collect();
    let rb_rev = render(&cam, &b_rev, DEPTH, RenderMode::Occlusion, 1);
    let t = ia_truth(&cam, &g, &Frame { beads: &a, ids: &ids, rendered: &ra }, &Frame { beads: &b_rev, ids: &ids_rev, rendered: &rb_rev }, DEPTH);
    // exact: each visible pixel of A and of B moves with its bead
    let w = cam.width_px;
    let mut exact = Vec::new();
    for j in 0..g.ny {
        for i in 0..g.nx {
            let (x0, y0) = (g.x0 + i * g.step, g.y0 + j * g.step);
            let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
            for r in y0..y0 + g.win {
                for c in x0..x0 + g.win {
                    for vis in [ra.visible[r * w + c], rb.visible[r * w + c]] {
                        if vis != u32::MAX {
                            su += disp[vis as usize][0];
                            sv += disp[vis as usize][1];
                            n += 1.0;
                        }
                    }
                }
            }
            exact.push(if n > 0.0 { [su / n, sv / n] } else { [f64::NAN; 2] });
        }
    }
    PhantomTruth { vis: t.vis, exact, bulk: t.bulk, spread: t.vis_spread, eps: t.eps_true }
}

/// Rigid shift: every visible pixel moves by (dx, dy), so the visible and
/// the bulk truth of every IA are exactly the shift and the spread is 0.
/// Tolerance 1e-9 px: the only error is the f64 rounding of the position
/// differences (|x| < 0.04 m: ~1e-17 m, 1e-13 px) and of the means.
#[test]
fn visible_truth_of_a_rigid_shift_is_the_shift() {
    let (dx, dy) = (2.3, -1.6);
    let PhantomTruth { vis, exact, bulk, spread, eps } = phantom(&|p| [p[0] + dx, p[1] + dy]);
    let mut n = 0;
    for k in 0..vis.len() {
        if vis[k][0].is_finite() {
            n += 1;
            assert!((vis[k][0] - dx).abs() < 1e-9 && (vis[k][1] - dy).abs() < 1e-9, "IA {k}: visible truth {:?}", vis[k]);
            assert!((exact[k][0] - dx).abs() < 1e-9 && (exact[k][1] - dy).abs() < 1e-9);
            // the variance E[d^2] - E[d]^2 cancels to ~1e-15 px^2: sqrt < 1e-6
            assert!(spread[k] < 1e-6, "IA {k}: spread {}", spread[k]);
        }
        if bulk[k][0].is_finite() {
            assert!((bulk[k][0] - dx).abs() < 1e-9 && (bulk[k][1] - dy).abs() < 1e-9, "IA {k}: bulk truth {:?}", bulk[k]);
        }
        assert!(eps[k].is_finite() && eps[k] >= 0.0 && eps[k] <= 1.0, "IA {k}: eps {}", eps[k]);
    }
    // the bed covers the frame: (192 - 32) / 16 + 1 = 11 by 15 IAs, all with beads
    assert_eq!(n, vis.len());
}

/// Rigid rotation by 1 degree about the frame centre: the visible truth is
/// the pixel-weighted mean of the beads' (different) displacements; the
/// emulator (beads matched by id between the frames, displacement from the
/// positions) must give the value computed from the rotation formula.
/// Tolerance 1e-9 px as above.
#[test]
fn visible_truth_of_a_rotation_is_the_pixel_weighted_bead_motion() {
    let (c, s) = (1f64.to_radians().cos(), 1f64.to_radians().sin());
    let (cx, cy) = (95.5, 127.5);
    let PhantomTruth { vis, exact, spread, .. } = phantom(&|p| {
        let (x, y) = (p[0] - cx, p[1] - cy);
        [cx + c * x - s * y, cy + s * x + c * y]
    });
    let mut max_spread: f64 = 0.0;
    for k in 0..vis.len() {
        assert!(vis[k][0].is_finite());
        assert!((vis[k][0] - exact[k][0]).abs() < 1e-9 && (vis[k][1] - exact[k][1]).abs() < 1e-9, "IA {k}: {:?} vs exact {:?}", vis[k], exact[k]);
        max_spread = max_spread.max(spread[k]);
    }
    // beads of one IA lie within ~53 px of each other (32 px + one bead):
    // their displacements differ by up to 53 px x 1 deg = 0.9 px, so the
    // spread is positive and below that
    assert!(max_spread > 0.01 && max_spread < 0.93, "spread {max_spread}");
}

/// Particle-free windows (camera noise only: the black freeboard) are
/// flagged by the low-signal test and replaced from their neighbours, and
/// no window of the packed bed is: the bead images' grey-level std is
/// hundreds of grey levels against a threshold of 5 x the noise (22 DN).
#[test]
fn particle_free_windows_are_flagged() {
    let cam = camera(192, 256);
    // beads only in the lower half of the frame (z < 128 px / M)
    let a = bed(192.0 / M, 0.0, 128.0 / M, 10000, 11);
    let b: Vec<Bead> = a.iter().map(|bd| Bead { x: bd.x + 1.2 / M, z: bd.z - 0.7 / M, ..*bd }).collect();
    let fa = expose(&cam, &render(&cam, &a, DEPTH, RenderMode::Occlusion, 1).img, 1);
    let fb = expose(&cam, &render(&cam, &b, DEPTH, RenderMode::Occlusion, 1).img, 2);
    let thr = 5.0 * cam.background_noise_dn();
    assert!((thr - 5.0 * (9.0f64 + 0.01 * 4095.0 / 4.0).sqrt()).abs() < 1e-9);
    let set = Settings { min_window_std: thr, ..Settings::default() };
    let vf = analyse(&fa, &fb, &set).expect("analysis");
    let g = &vf.grid;
    for j in 0..g.ny {
        for i in 0..g.nx {
            let k = j * g.nx + i;
            let y0 = g.y0 + j * g.step;
            // bead-free rows: image y < 128 - 1 (beads' tops reach z = 128 px / M)
            if y0 + g.win < 120 {
                assert!(!vf.valid[k], "particle-free IA ({i}, {j}) not flagged");
            }
            // rows well inside the bed (2 bead diameters below its top)
            if y0 > 128 + 42 {
                assert!(vf.valid[k], "bed IA ({i}, {j}) flagged");
            }
            assert!(vf.u[k].is_finite() && vf.v[k].is_finite());
        }
    }
}
