//! The windbox (`docs/scenes.md`, Windbox): two identical spouts fed from
//! one plenum share its gas evenly, a blocked one passes nothing, openings
//! of different open area split the feed as the orifice law says, a bed over
//! one spout shifts the feed to the other through the windbox pressure, and
//! the gas mass of windbox plus column is conserved.

use spoutlab::config::parse_case;
use spoutlab::sim::Simulation;
use std::path::Path;

/// A 0.06 x 0.01 x 0.2 m column of 5 mm cells, two 5 mm spouts (x 0.010-0.015
/// and 0.045-0.050) under a closed plate, a windbox 5 cm deep; one frozen
/// bead high in a corner (the gas sees an empty column).
fn column(windbox_extra: &str, phi_b: f64) -> Simulation {
    column_case(0.0, windbox_extra, phi_b).unwrap()
}

/// [`column`] with a background velocity `u_bg` (m/s) through the plate.
fn column_case(u_bg: f64, windbox_extra: &str, phi_b: f64) -> Result<Simulation, spoutlab::error::InputError> {
    column_with(ONE_BEAD, u_bg, windbox_extra, phi_b)
}

/// One bead high in a corner, out of the gas's way.
const ONE_BEAD: &str = "count = 1\nregion_min_m = [0.0, 0.0, 0.18]\nregion_max_m = [0.01, 0.01, 0.2]";

/// [`column_case`] with the frozen beads of `placement` (the lines of one
/// `[[placement]]` table after `species`).
fn column_with(placement: &str, u_bg: f64, windbox_extra: &str, phi_b: f64) -> Result<Simulation, spoutlab::error::InputError> {
    let text = format!(
        r#"
name = "windbox_test"
[domain]
shape = "box"
size_m = [0.06, 0.01, 0.2]
[[species]]
name = "glass"
diameter_m = 3.0e-3
density_kg_m3 = 2505.0
[contact.pp]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = 1.0e4
[contact.pw]
e_n = 0.9
e_t = 0.33
mu = 0.1
k_n = 1.0e4
[[placement]]
species = "glass"
{placement}
[time]
dt_coll_s = 1.0e-5
end_s = 0.1
[gas]
cells = [12, 1, 40]
dt_flow_s = 1.0e-4
background_velocity_m_s = {u_bg}
[[gas.inlet]]
name = "a"
min_m = [0.010, 0.0]
max_m = [0.015, 0.01]
velocity_m_s = 17.3
[[gas.inlet]]
name = "b"
min_m = [0.045, 0.0]
max_m = [0.050, 0.01]
velocity_m_s = 17.3
open_fraction = {phi_b}
[gas.windbox]
height_m = 0.05
{windbox_extra}
"#
    );
    let case = parse_case(Path::new("windbox.toml"), &text, &[]).unwrap();
    let mut sim = Simulation::build(Path::new("windbox.toml"), &case)?;
    sim.flow.as_mut().unwrap().frozen = true;
    let k = sim.granularity();
    sim.advance(437 * k).unwrap();
    Ok(sim)
}

fn split(sim: &Simulation) -> (f64, f64, f64) {
    let w = sim.flow.as_ref().unwrap().windbox.as_ref().unwrap();
    let s = w.split();
    assert_eq!(w.openings, ["background", "a", "b"]);
    (s[0], s[1], s[2])
}

#[test]
fn one_spout_blocked_at_the_plate_sends_the_spout_gas_through_the_other() {
    let sim = column("[[gas.windbox.blocked]]\nmin_m = [0.04, 0.0]\nmax_m = [0.06, 0.01]", 1.0);
    let (bg, a, b) = split(&sim);
    assert_eq!(bg, 0.0);
    assert!(a / (a + b) > 0.95, "open spout {a}, blocked {b}");
}

#[test]
fn two_identical_spouts_split_evenly() {
    let sim = column("", 1.0);
    let (_, a, b) = split(&sim);
    assert!((a - b).abs() < 0.05 * 0.5 * (a + b), "a {a}, b {b}");
}

#[test]
fn openings_split_the_feed_by_their_open_area() {
    // Same pressure difference over both openings (the column above is
    // nearly uniform): by the orifice law the flows go as phi, 1 : 0.4.
    let sim = column("", 0.4);
    let (_, a, b) = split(&sim);
    assert!((a / b - 2.5).abs() < 0.03 * 2.5, "ratio {}", a / b);
}

#[test]
fn a_design_background_fraction_delivers_the_design_velocities() {
    // phi_bg = u_bg / u_sp makes every orifice drop equal at the design
    // flow: over a nearly uniform column the windbox then passes u A through
    // each opening, background (10 of 12 plate cells) and both spouts.
    let u_bg = 1.37;
    let sim = column_case(u_bg, "background_open_fraction = \"design\"", 1.0).unwrap();
    let (bg, a, b) = split(&sim);
    let design = [u_bg * 10.0, 17.3, 17.3];
    let total: f64 = design.iter().sum();
    for (got, want) in [bg, a, b].iter().zip(design) {
        assert!((got - want / total).abs() < 0.03 * want / total, "share {got}, design {}", want / total);
    }
}

#[test]
fn a_design_background_fraction_needs_matched_inlets() {
    let e = column_case(1.37, "background_open_fraction = \"design\"", 0.4).err().expect("inlets of different u / phi refused");
    let line = e.to_string();
    assert!(line.contains("gas.windbox.background_open_fraction") && line.contains("gas.inlet[1]"), "{line}");
}

#[test]
fn gas_mass_of_windbox_and_column_is_conserved() {
    let sim = column("discharge_coefficient = 0.7\nbackground_open_fraction = 0.05", 0.6);
    let f = sim.flow.as_ref().unwrap();
    let r = &f.report;
    let w = f.windbox.as_ref().unwrap();
    // The feed is the plate's design flow (2 x 17.3 m/s x 5e-5 m^2) at the
    // outlet density, for 437 flow steps.
    let rho = 101_325.0 * 0.02896 / (8.314_462_618 * 293.15);
    let want = 2.0 * 17.3 * 5e-5 * rho * 437.0 * 1e-4;
    assert!((w.fed_kg - want).abs() < 1e-12 * want, "fed {} vs {want}", w.fed_kg);
    assert!(r.mass_balance_error.abs() < 1e-6, "mass balance error {} of the throughput", r.mass_balance_error);
    assert!(w.split()[0] > 0.0, "the perforated background passes gas");
}

/// Mass flow of the last step through each opening (background, a, b), kg/s.
fn flows(sim: &Simulation) -> [f64; 3] {
    let w = sim.flow.as_ref().unwrap().windbox.as_ref().unwrap();
    let mut q = [0.0; 3];
    for f in &w.faces {
        q[f.opening] += f.flow_kg_s;
    }
    q
}

#[test]
fn a_bed_over_one_spout_sends_the_windbox_gas_through_the_other() {
    // The spouts interact through the windbox pressure: a packed (frozen)
    // bed of 3 mm beads in a touching cubic lattice (eps 0.48), 4 cm deep,
    // over the right half (spout b) only resists its gas: Ergun gives about
    // 1 kPa at b's even-split flow if it spread over the bed, against an
    // orifice drop of about 500 Pa, which balances near a third of the feed
    // through b (less resistance where the gas escapes sideways to the free
    // half). So the bed pressure above b rises, the windbox pressure rises
    // with it and the feed shifts to the open spout a.
    let bed = "count = 390\nmethod = \"lattice\"\nspacing_over_d = 1.0\nregion_min_m = [0.03, 0.0, 0.0]\nregion_max_m = [0.06, 0.01, 0.04]";
    let open = column("", 1.0);
    let under = column_with(bed, 0.0, "", 1.0).unwrap();
    assert_eq!(under.dem.p.len(), 390);
    let (q0, q1) = (flows(&open), flows(&under));
    let share = |q: [f64; 3]| q[2] / (q[1] + q[2]);
    assert!((share(q0) - 0.5).abs() < 0.025, "no bed: share of b {}", share(q0));
    assert!(share(q1) < 0.45, "bed over b: share of b {}", share(q1));
    // The feed is the same; all of it leaves through the two spouts.
    for q in [q0, q1] {
        assert!(q[0] == 0.0 && ((q[1] + q[2]) / (q0[1] + q0[2]) - 1.0).abs() < 0.01, "{q:?}");
    }
    let (w0, w1) = (open.flow.as_ref().unwrap().windbox.as_ref().unwrap(), under.flow.as_ref().unwrap().windbox.as_ref().unwrap());
    let above = |cell: usize| under.flow.as_ref().unwrap().gas.p[cell];
    let (pa, pb) = (w1.faces.iter().find(|f| f.opening == 1).unwrap(), w1.faces.iter().find(|f| f.opening == 2).unwrap());
    assert!(above(pb.cell) > above(pa.cell), "bed pressure above b {} Pa, above a {} Pa", above(pb.cell), above(pa.cell));
    assert!(w1.p_gauge > w0.p_gauge, "windbox pressure {} Pa with the bed, {} Pa without", w1.p_gauge, w0.p_gauge);
    // Each face passes the orifice flow (W1) of its own pressure difference
    // (steady state: the response time has long passed).
    let gas = &under.flow.as_ref().unwrap().gas;
    for f in &w1.faces {
        let dp = w1.p_gauge - gas.p[f.cell];
        let rho = w1.rho_per_pa * (w1.p_out + w1.p_gauge);
        let want = f.k_m2 * (2.0 * rho * dp).sqrt();
        assert!((f.flow_kg_s - want).abs() < 0.01 * want, "face {}: {} kg/s, orifice law {want}", f.face, f.flow_kg_s);
    }
}
