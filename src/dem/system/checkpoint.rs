//! The DEM system's checkpoint section (`docs/architecture.md`,
//! Checkpoints): everything the next collision step reads, bit for bit —
//! particle state and last forces, the neighbour list as it stands (rows,
//! partners, contact histories, last pair forces, activity flags, reverse
//! index, positions at the last build), wall histories and masks, the
//! coupling's per-particle forces, wall-force tracking, statistics, time
//! and the displacement since the last build; the particles' masses, radii
//! and inertias, per-particle restitution, skin and damping tables as they
//! stand (wet particles change them, `docs/wet.md`). The monodisperse
//! constants, which follow from those, are rebuilt.

use super::DemSystem;
use crate::dem::contact::{History, PairForce};
use crate::dem::damping::DampingTable;
use crate::dem::packed::Mono;
use crate::io::checkpoint::{same_len, Checkpoint, Decoder, Encoder};

fn save_hist(out: &mut Encoder, h: &[History]) {
    out.v3s(&h.iter().map(|h| h.spring).collect::<Vec<_>>());
    out.v3s(&h.iter().map(|h| h.normal).collect::<Vec<_>>());
}

fn load_hist(d: &mut Decoder, n: usize, what: &str) -> Result<Vec<History>, String> {
    let spring = d.v3s_of(n, what)?;
    let normal = d.v3s_of(n, what)?;
    Ok(spring.into_iter().zip(normal).map(|(spring, normal)| History { spring, normal }).collect())
}

impl Checkpoint for DemSystem {
    fn section(&self) -> String {
        "dem".into()
    }

    fn save(&self, out: &mut Encoder) {
        let p = &self.p;
        out.u64(p.len() as u64);
        for v in [&p.pos, &p.vel, &p.omega, &p.force, &p.torque] {
            out.v3s(v);
        }
        out.f64(self.time);
        let nl = &self.nl;
        out.u32s(&nl.start);
        out.u32s(&nl.partner);
        save_hist(out, &nl.hist);
        out.v3s(&nl.out.iter().map(|f| f.force).collect::<Vec<_>>());
        out.v3s(&nl.out.iter().map(|f| f.n_cross_ft).collect::<Vec<_>>());
        out.raw(&nl.active);
        out.u32s(&nl.rev_start);
        out.u32s(&nl.rev_pair);
        out.v3s(&nl.pos_at_build);
        out.u64(nl.builds);
        save_hist(out, &self.wall_hist);
        out.u64s(&self.wall_mask);
        out.v3s(&self.ext_force);
        out.f64s(&self.drag_coef);
        out.v3s(&self.drag_gas_vel);
        out.bool(self.track_wall_force);
        out.v3s(&self.wall_force);
        out.v3s(&self.wall_impulse);
        let s = &self.stats;
        for v in [s.steps, s.wall_contacts as u64, s.pp_collisions, s.pw_collisions, s.rebuilds] {
            out.u64(v);
        }
        out.f64(s.max_overlap_over_d);
        out.f64(s.rebuild_s);
        out.f64(self.max_disp_sq);
        out.bool(self.forces_valid);
        for v in [&p.mass, &p.inv_mass, &p.radius, &p.inv_inertia] {
            out.f64s(v);
        }
        out.f64s(self.restitution.as_ref().map_or(&[][..], |r| &r.e_n[..]));
        out.f64(self.nl.skin);
        out.f64s(&self.pp_damping.to_f64s());
        out.f64s(&self.pw_damping.to_f64s());
    }

    fn restore(&mut self, d: &mut Decoder) -> Result<(), String> {
        let n = self.p.len();
        let saved = d.u64()? as usize;
        if saved != n {
            return Err(format!("{saved} particles saved, the scene places {n}"));
        }
        self.p.pos = d.v3s_of(n, "positions")?;
        self.p.vel = d.v3s_of(n, "velocities")?;
        self.p.omega = d.v3s_of(n, "angular velocities")?;
        self.p.force = d.v3s_of(n, "forces")?;
        self.p.torque = d.v3s_of(n, "torques")?;
        self.time = d.f64()?;
        let nl = &mut self.nl;
        nl.start = d.u32s()?;
        nl.partner = d.u32s()?;
        let pairs = nl.partner.len();
        if !(nl.start.is_empty() || (nl.start.len() == n + 1 && nl.start[n] as usize == pairs)) {
            return Err("neighbour list rows do not match the pairs".into());
        }
        nl.hist = load_hist(d, pairs, "pair histories")?;
        let force = d.v3s_of(pairs, "pair forces")?;
        let nct = d.v3s_of(pairs, "pair torques")?;
        nl.out = force.into_iter().zip(nct).map(|(force, n_cross_ft)| PairForce { force, n_cross_ft }).collect();
        nl.active = same_len(d.raw()?.to_vec(), pairs, "pair flags")?;
        nl.rev_start = d.u32s()?;
        nl.rev_pair = same_len(d.u32s()?, pairs, "reverse index")?;
        nl.pos_at_build = d.v3s()?;
        nl.builds = d.u64()?;
        self.wall_hist = load_hist(d, self.wall_hist.len(), "wall histories")?;
        self.wall_mask = same_len(d.u64s()?, n, "wall masks")?;
        self.ext_force = d.v3s()?;
        self.drag_coef = d.f64s()?;
        self.drag_gas_vel = d.v3s()?;
        self.track_wall_force = d.bool()?;
        self.wall_force = d.v3s()?;
        self.wall_impulse = d.v3s()?;
        let s = &mut self.stats;
        s.steps = d.u64()?;
        s.wall_contacts = d.u64()? as usize;
        s.pp_collisions = d.u64()?;
        s.pw_collisions = d.u64()?;
        s.rebuilds = d.u64()?;
        s.max_overlap_over_d = d.f64()?;
        s.rebuild_s = d.f64()?;
        self.max_disp_sq = d.f64()?;
        self.forces_valid = d.bool()?;
        self.p.mass = d.f64s_of(n, "masses")?;
        self.p.inv_mass = d.f64s_of(n, "inverse masses")?;
        self.p.radius = d.f64s_of(n, "radii")?;
        self.p.inv_inertia = d.f64s_of(n, "inverse inertias")?;
        let e_n = d.f64s()?;
        match self.restitution.as_mut() {
            Some(r) => r.e_n = same_len(e_n, n, "per-particle restitution")?,
            None if !e_n.is_empty() => return Err("per-particle restitution saved, the scene has none".into()),
            None => {}
        }
        self.nl.skin = d.f64()?;
        let (pp, pw) = (d.f64s()?, d.f64s()?);
        if self.nl.builds > 0 {
            self.pp_damping = DampingTable::from_f64s(&pp)?;
            self.pw_damping = DampingTable::from_f64s(&pw)?;
            // What the last neighbour build derived from the masses.
            self.mono = Mono::of(&self.p.mass, &self.p.radius, &self.pp_damping, &self.pw_damping);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::io::checkpoint::Sections;
    use crate::V3;
    use std::path::Path;

    #[test]
    fn a_restored_system_steps_like_the_original() {
        let case = crate::config::load_case(Path::new("cases/quickstart.toml"), &["time.end_s=0.01".to_string()]).unwrap();
        let mut a = crate::dem::build(Path::new("q"), &case).unwrap();
        // The lattice has settled onto the floor by then: pair and wall
        // contacts carry histories across the checkpoint.
        for _ in 0..1437 {
            a.step().unwrap();
        }
        assert!(a.pair_contacts() > 0 && a.stats.wall_contacts > 0, "{} pair, {} wall contacts", a.pair_contacts(), a.stats.wall_contacts);
        let sec = Sections::of(&[&a]);
        let mut b = crate::dem::build(Path::new("q"), &case).unwrap();
        sec.restore(Path::new("c"), &mut [&mut b]).unwrap();
        for _ in 0..211 {
            a.step().unwrap();
            b.step().unwrap();
        }
        let bits = |v: &[V3]| v.iter().flat_map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()]).collect::<Vec<_>>();
        for (what, x, y) in [("positions", &a.p.pos, &b.p.pos), ("velocities", &a.p.vel, &b.p.vel), ("spins", &a.p.omega, &b.p.omega)] {
            let differ = bits(x).iter().zip(bits(y)).filter(|(u, v)| *u != v).count();
            assert_eq!(differ, 0, "{what}: {differ} components differ after the restore");
        }
        assert_eq!(a.stats.pp_collisions, b.stats.pp_collisions);
    }
}
