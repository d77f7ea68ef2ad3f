//! `truth.xmf`: the XDMF 2 sidecar of `truth.h5` that ParaView's and
//! VisIt's XDMF readers open (`docs/interface.md`). It holds no data, only
//! the layout: a temporal collection of particle snapshots (one vertex per
//! particle with id, radius, velocity and angular velocity) and, with gas
//! fields, a temporal collection of the gas grid (a co-rectilinear mesh of
//! cell corners; eps_f, u_f, p and the `inside` mask as cell data).
//!
//! XDMF lists mesh dimensions slowest axis first, so the grid's node
//! counts, origin and spacing appear as (z, y, x), matching the (nz, ny, nx)
//! arrays of `truth.h5`; the viewer shows x, y, z in metres.

use crate::io::atomic::write_atomic;
use anyhow::Result;
use std::fmt::Write as _;
use std::path::Path;

/// One particle snapshot: its time (s), particle count and HDF5 group.
#[derive(Debug, Clone)]
pub struct ParticleSnap {
    pub time_s: f64,
    pub count: usize,
    pub group: String,
    /// Whether the snapshot holds the moisture content X_w (wet runs).
    pub moisture: bool,
}

/// The gas grid of a truth file and its snapshots (time s, HDF5 group).
#[derive(Debug, Clone)]
pub struct GasLayout {
    /// Cells along x, y, z.
    pub cells: [usize; 3],
    /// Cell size along x, y, z, m.
    pub h: [f64; 3],
    /// Lower corner of the grid, m.
    pub lo: [f64; 3],
    /// HDF5 path of the (nz, ny, nx) u8 mask, 1 inside the domain.
    pub mask: String,
    pub snaps: Vec<(f64, String)>,
}

/// A data item pointing into the HDF5 file `h5` (a name beside the sidecar).
fn h5_item(h5: &str, path: &str, dims: &str, number: &str, precision: u8) -> String {
    format!("<DataItem Dimensions=\"{dims}\" NumberType=\"{number}\" Precision=\"{precision}\" Format=\"HDF\">{h5}:{path}</DataItem>")
}

/// An attribute (`Scalar` or `Vector`) with its unit as an Information element.
fn attribute(name: &str, kind: &str, center: &str, units: &str, item: &str) -> String {
    format!(
        "        <Attribute Name=\"{name}\" AttributeType=\"{kind}\" Center=\"{center}\">\n          <Information Name=\"units\" Value=\"{units}\"/>\n          {item}\n        </Attribute>\n"
    )
}

/// The particle collection.
fn particles_xml(h5: &str, snaps: &[ParticleSnap]) -> String {
    let mut s = String::from("    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
    for p in snaps {
        let (n, g) = (p.count, &p.group);
        let _ = writeln!(s, "      <Grid Name=\"particles_{:.6e}\" GridType=\"Uniform\">\n        <Time Value=\"{:e}\"/>", p.time_s, p.time_s);
        let _ = writeln!(s, "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\" NodesPerElement=\"1\"/>");
        let _ = writeln!(
            s,
            "        <Geometry GeometryType=\"XYZ\">\n          {}\n        </Geometry>",
            h5_item(h5, &format!("{g}/position"), &format!("{n} 3"), "Float", 8)
        );
        s.push_str(&attribute("id", "Scalar", "Node", "1", &h5_item(h5, &format!("{g}/id"), &n.to_string(), "UInt", 4)));
        s.push_str(&attribute("radius", "Scalar", "Node", "m", &h5_item(h5, &format!("{g}/radius"), &n.to_string(), "Float", 8)));
        s.push_str(&attribute("velocity", "Vector", "Node", "m/s", &h5_item(h5, &format!("{g}/velocity"), &format!("{n} 3"), "Float", 8)));
        let w = h5_item(h5, &format!("{g}/angular_velocity"), &format!("{n} 3"), "Float", 8);
        s.push_str(&attribute("angular_velocity", "Vector", "Node", "rad/s", &w));
        if p.moisture {
            s.push_str(&attribute("moisture", "Scalar", "Node", "kg/kg", &h5_item(h5, &format!("{g}/moisture"), &n.to_string(), "Float", 8)));
        }
        s.push_str("      </Grid>\n");
    }
    s.push_str("    </Grid>\n");
    s
}

/// The gas collection: a co-rectilinear mesh of (nz+1, ny+1, nx+1) corners.
fn gas_xml(h5: &str, g: &GasLayout) -> String {
    let [nx, ny, nz] = g.cells;
    let cells = format!("{nz} {ny} {nx}");
    let mut s = String::from("    <Grid Name=\"gas\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
    for (t, grp) in &g.snaps {
        let _ = writeln!(s, "      <Grid Name=\"gas_{t:.6e}\" GridType=\"Uniform\">\n        <Time Value=\"{t:e}\"/>");
        let _ = writeln!(s, "        <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"{} {} {}\"/>", nz + 1, ny + 1, nx + 1);
        let _ = writeln!(s, "        <Geometry GeometryType=\"ORIGIN_DXDYDZ\">");
        let _ = writeln!(
            s,
            "          <DataItem Name=\"Origin\" Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">{:e} {:e} {:e}</DataItem>",
            g.lo[2], g.lo[1], g.lo[0]
        );
        let _ = writeln!(
            s,
            "          <DataItem Name=\"Spacing\" Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">{:e} {:e} {:e}</DataItem>",
            g.h[2], g.h[1], g.h[0]
        );
        s.push_str("        </Geometry>\n");
        s.push_str(&attribute("eps_f", "Scalar", "Cell", "1", &h5_item(h5, &format!("{grp}/eps_f"), &cells, "Float", 8)));
        s.push_str(&attribute("u_f", "Vector", "Cell", "m/s", &h5_item(h5, &format!("{grp}/u_f"), &format!("{cells} 3"), "Float", 8)));
        s.push_str(&attribute("p", "Scalar", "Cell", "Pa", &h5_item(h5, &format!("{grp}/p"), &cells, "Float", 8)));
        s.push_str(&attribute("inside", "Scalar", "Cell", "1", &h5_item(h5, &g.mask, &cells, "UChar", 1)));
        s.push_str("      </Grid>\n");
    }
    s.push_str("    </Grid>\n");
    s
}

/// The whole sidecar text for the HDF5 file named `h5` (relative to the
/// sidecar's folder).
pub fn xdmf_text(h5: &str, particles: &[ParticleSnap], gas: Option<&GasLayout>) -> String {
    let mut s = String::from("<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n  <Domain>\n");
    s.push_str("    <Information Name=\"axes\" Value=\"x, y, z in m (z up); grid arrays in truth.h5 are (nz, ny, nx), x fastest\"/>\n");
    s.push_str(&particles_xml(h5, particles));
    if let Some(g) = gas.filter(|g| !g.snaps.is_empty()) {
        s.push_str(&gas_xml(h5, g));
    }
    s.push_str("  </Domain>\n</Xdmf>\n");
    s
}

/// Write the sidecar `path` for the HDF5 file `h5` beside it (atomically).
pub fn write_xdmf(path: &Path, h5: &str, particles: &[ParticleSnap], gas: Option<&GasLayout>) -> Result<()> {
    write_atomic(path, xdmf_text(h5, particles, gas).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_is_listed_slowest_axis_first() {
        let gas =
            GasLayout { cells: [4, 3, 2], h: [0.1, 0.2, 0.3], lo: [1.0, 2.0, 3.0], mask: "/gas/inside".into(), snaps: vec![(0.5, "/gas/snap_000000".into())] };
        let p = [ParticleSnap { time_s: 0.5, count: 7, group: "/particles/snap_000000".into(), moisture: false }];
        let x = xdmf_text("truth.h5", &p, Some(&gas));
        assert!(x.contains("Dimensions=\"3 4 5\""), "corners (nz+1, ny+1, nx+1)");
        assert!(x.contains(">3e0 2e0 1e0<") && x.contains(">3e-1 2e-1 1e-1<"), "origin and spacing as (z, y, x)");
        assert!(x.contains("Dimensions=\"2 3 4 3\""), "u_f is (nz, ny, nx, 3)");
        assert!(x.contains("truth.h5:/particles/snap_000000/position") && x.contains("NumberOfElements=\"7\""));
        assert_eq!(x.matches("<Time ").count(), 2);
        assert!(!x.contains("moisture"), "a dry snapshot has no moisture field");
        let wet = [ParticleSnap { moisture: true, ..p[0].clone() }];
        let x = xdmf_text("truth.h5", &wet, None);
        assert!(x.contains("Attribute Name=\"moisture\"") && x.contains("truth.h5:/particles/snap_000000/moisture"), "{x}");
    }
}
