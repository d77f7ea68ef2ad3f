//! The checkpoint file of a run (`docs/architecture.md`, Checkpoints): a
//! set of named sections, one per stage whose state a resumed run needs
//! (particles, contact histories, gas fields, recorder, each instrument),
//! each stage encoding its own state bit for bit ([`Encoder`], [`Decoder`]).
//!
//! Layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `SPOUTCKP` |
//! | 4 | format version (u32) |
//! | 4 | number of sections (u32) |
//! | per section | name length (u32), name (UTF-8), data length (u64), data |
//! | 4 | CRC-32 (IEEE) of every byte before it |
//! | 8 | total file length, trailer included (u64) |
//!
//! A file is written atomically ([`crate::io::atomic`]); reading checks the
//! length first (a truncated file), then the checksum (a damaged one), and
//! refuses either with an [`InputError`] naming the file, before any
//! section is handed to a stage.

use crate::error::InputError;
use crate::V3;
use anyhow::Result;
use std::collections::BTreeMap;
use std::path::Path;

const MAGIC: &[u8; 8] = b"SPOUTCKP";
/// Format version this build writes and reads.
pub const VERSION: u32 = 1;
/// Bytes of the trailer (checksum and total length).
const TRAILER: usize = 4 + 8;

/// A stage whose state goes into a checkpoint: one section each. Adding a
/// stage to checkpoints is implementing this and listing it where the run
/// saves and restores its sections.
pub trait Checkpoint {
    /// Section name, unique within a run (e.g. `dem`, `gas`, `recorder`,
    /// `instrument.pept`).
    fn section(&self) -> String;
    /// Append the state, bit for bit.
    fn save(&self, out: &mut Encoder);
    /// Replace the state with a saved one.
    fn restore(&mut self, data: &mut Decoder) -> Result<(), String>;
}

/// Named sections of one checkpoint.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sections {
    map: BTreeMap<String, Vec<u8>>,
}

impl Sections {
    /// The sections of these stages, in their order.
    pub fn of(stages: &[&dyn Checkpoint]) -> Sections {
        let mut s = Sections::default();
        for st in stages {
            let mut e = Encoder::default();
            st.save(&mut e);
            s.map.insert(st.section(), e.bytes);
        }
        s
    }

    /// Hand every stage its section (each must be present and read whole).
    pub fn restore(&self, file: &Path, stages: &mut [&mut dyn Checkpoint]) -> Result<(), InputError> {
        for st in stages.iter_mut() {
            let name = st.section();
            let data = self.map.get(&name).ok_or_else(|| InputError::new(file, &name, "section missing from the checkpoint"))?;
            let mut d = Decoder::new(data);
            st.restore(&mut d).map_err(|e| InputError::new(file, &name, e))?;
            if !d.is_empty() {
                return Err(InputError::new(file, &name, format!("{} bytes left over after the section", d.rest.len())));
            }
        }
        Ok(())
    }

    pub fn insert(&mut self, name: &str, data: Vec<u8>) {
        self.map.insert(name.to_string(), data);
    }

    pub fn get(&self, name: &str) -> Option<&[u8]> {
        self.map.get(name).map(Vec::as_slice)
    }

    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&(self.map.len() as u32).to_le_bytes());
        for (name, data) in &self.map {
            b.extend_from_slice(&(name.len() as u32).to_le_bytes());
            b.extend_from_slice(name.as_bytes());
            b.extend_from_slice(&(data.len() as u64).to_le_bytes());
            b.extend_from_slice(data);
        }
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        let total = (b.len() + 8) as u64;
        b.extend_from_slice(&total.to_le_bytes());
        b
    }

    /// Parse a file's bytes (`file` names it in errors): length, then
    /// checksum, then the sections.
    pub fn from_bytes(file: &Path, b: &[u8]) -> Result<Sections, InputError> {
        let bad = |p: String| InputError::new(file, "", p);
        if b.len() < MAGIC.len() + 8 + TRAILER || &b[..8] != MAGIC {
            return Err(bad("not a spoutlab checkpoint (no SPOUTCKP header)".into()));
        }
        let total = u64::from_le_bytes(b[b.len() - 8..].try_into().unwrap_or_default());
        if total != b.len() as u64 {
            return Err(bad(format!("truncated or extended checkpoint: {} bytes, the trailer says {total}", b.len())));
        }
        let body = &b[..b.len() - TRAILER];
        let crc = u32::from_le_bytes(b[b.len() - TRAILER..b.len() - 8].try_into().unwrap_or_default());
        if crc32fast::hash(body) != crc {
            return Err(bad("damaged checkpoint: checksum mismatch".into()));
        }
        let mut d = Decoder::new(&body[8..]);
        let version = d.u32().map_err(&bad)?;
        if version != VERSION {
            return Err(bad(format!("checkpoint format version {version}, this build reads {VERSION}")));
        }
        let n = d.u32().map_err(&bad)?;
        let mut map = BTreeMap::new();
        for _ in 0..n {
            let len = d.u32().map_err(&bad)? as usize;
            let name = String::from_utf8(d.take(len).map_err(&bad)?.to_vec()).map_err(|_| bad("section name is not UTF-8".into()))?;
            let len = d.u64().map_err(&bad)? as usize;
            map.insert(name, d.take(len).map_err(&bad)?.to_vec());
        }
        if !d.is_empty() {
            return Err(bad("bytes after the last section".into()));
        }
        Ok(Sections { map })
    }

    /// Write atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::io::atomic::write_atomic(path, &self.to_bytes())
    }

    /// Read and verify `path`.
    pub fn read(path: &Path) -> Result<Sections, InputError> {
        let b = std::fs::read(path).map_err(|e| InputError::new(path, "", format!("cannot read the checkpoint: {e}")))?;
        Sections::from_bytes(path, &b)
    }
}

/// Bit-exact little-endian encoding of a stage's state.
#[derive(Debug, Clone, Default)]
pub struct Encoder {
    pub bytes: Vec<u8>,
}

impl Encoder {
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }

    /// A length-prefixed slice of f64.
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.f64(x);
        }
    }

    /// A length-prefixed byte string.
    pub fn raw(&mut self, v: &[u8]) {
        self.u64(v.len() as u64);
        self.bytes.extend_from_slice(v);
    }

    pub fn bool(&mut self, v: bool) {
        self.u64(u64::from(v));
    }

    /// A length-prefixed slice of u32.
    pub fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// A length-prefixed slice of u64.
    pub fn u64s(&mut self, v: &[u64]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.u64(x);
        }
    }

    /// A length-prefixed slice of 3-vectors (x, y, z each).
    pub fn v3s(&mut self, v: &[V3]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(x.x);
            self.f64(x.y);
            self.f64(x.z);
        }
    }

    /// A length-prefixed slice of [f64; 3].
    pub fn arr3s(&mut self, v: &[[f64; 3]]) {
        self.u64(v.len() as u64);
        for x in v {
            x.iter().for_each(|&c| self.f64(c));
        }
    }

    /// A UTF-8 string.
    pub fn str(&mut self, v: &str) {
        self.raw(v.as_bytes());
    }
}

/// Reads what an [`Encoder`] wrote; every read is bounds-checked.
#[derive(Debug, Clone)]
pub struct Decoder<'a> {
    rest: &'a [u8],
}

impl<'a> Decoder<'a> {
    pub fn new(b: &'a [u8]) -> Self {
        Decoder { rest: b }
    }

    pub fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if n > self.rest.len() {
            return Err(format!("needs {n} more bytes, {} left", self.rest.len()));
        }
        let (a, b) = self.rest.split_at(n);
        self.rest = b;
        Ok(a)
    }

    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap_or_default()))
    }

    pub fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap_or_default()))
    }

    pub fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }

    /// A length-prefixed slice of f64.
    pub fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.u64()? as usize;
        if n > self.rest.len() / 8 {
            return Err(format!("{n} values announced, {} bytes left", self.rest.len()));
        }
        (0..n).map(|_| self.f64()).collect()
    }

    /// A length-prefixed byte string.
    pub fn raw(&mut self) -> Result<&'a [u8], String> {
        let n = self.u64()? as usize;
        self.take(n)
    }

    pub fn bool(&mut self) -> Result<bool, String> {
        match self.u64()? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(format!("{v} is not a flag (0 or 1)")),
        }
    }

    /// A length announced for items of `size` bytes, checked against what is left.
    fn count(&mut self, size: usize) -> Result<usize, String> {
        let n = self.u64()? as usize;
        if n > self.rest.len() / size {
            return Err(format!("{n} values announced, {} bytes left", self.rest.len()));
        }
        Ok(n)
    }

    /// A length-prefixed slice of u32.
    pub fn u32s(&mut self) -> Result<Vec<u32>, String> {
        let n = self.count(4)?;
        (0..n).map(|_| self.u32()).collect()
    }

    /// A length-prefixed slice of u64.
    pub fn u64s(&mut self) -> Result<Vec<u64>, String> {
        let n = self.count(8)?;
        (0..n).map(|_| self.u64()).collect()
    }

    /// A length-prefixed slice of 3-vectors.
    pub fn v3s(&mut self) -> Result<Vec<V3>, String> {
        let n = self.count(24)?;
        (0..n).map(|_| Ok(V3::new(self.f64()?, self.f64()?, self.f64()?))).collect()
    }

    /// A length-prefixed slice of [f64; 3].
    pub fn arr3s(&mut self) -> Result<Vec<[f64; 3]>, String> {
        let n = self.count(24)?;
        (0..n).map(|_| Ok([self.f64()?, self.f64()?, self.f64()?])).collect()
    }

    /// A UTF-8 string.
    pub fn str(&mut self) -> Result<String, String> {
        String::from_utf8(self.raw()?.to_vec()).map_err(|_| "a string that is not UTF-8".to_string())
    }

    /// A vector of exactly `n` f64 (a field whose size the case fixes).
    pub fn f64s_of(&mut self, n: usize, what: &str) -> Result<Vec<f64>, String> {
        let v = self.f64s()?;
        same_len(v, n, what)
    }

    /// A vector of exactly `n` 3-vectors.
    pub fn v3s_of(&mut self, n: usize, what: &str) -> Result<Vec<V3>, String> {
        let v = self.v3s()?;
        same_len(v, n, what)
    }
}

/// `v` when it holds `n` items, else the mismatch (a checkpoint of another scene).
pub fn same_len<T>(v: Vec<T>, n: usize, what: &str) -> Result<Vec<T>, String> {
    if v.len() == n {
        Ok(v)
    } else {
        Err(format!("{what}: {} values saved, the scene has {n}", v.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stand-in stage: a time, a series and a seed.
    #[derive(Debug, Default, PartialEq)]
    struct Stage {
        time: f64,
        series: Vec<f64>,
        rng: u64,
    }

    impl Checkpoint for Stage {
        fn section(&self) -> String {
            "stage".into()
        }
        fn save(&self, out: &mut Encoder) {
            out.f64(self.time);
            out.f64s(&self.series);
            out.u64(self.rng);
        }
        fn restore(&mut self, d: &mut Decoder) -> Result<(), String> {
            self.time = d.f64()?;
            self.series = d.f64s()?;
            self.rng = d.u64()?;
            Ok(())
        }
    }

    fn sample() -> Stage {
        Stage { time: 0.1 + 0.2, series: vec![-0.0, f64::MIN_POSITIVE, 1.0 / 3.0, 6.02e23], rng: 0x9e37_79b9_7f4a_7c15 }
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let s = sample();
        let bytes = Sections::of(&[&s]).to_bytes();
        let back = Sections::from_bytes(Path::new("c.ckp"), &bytes).unwrap();
        let mut r = Stage::default();
        back.restore(Path::new("c.ckp"), &mut [&mut r]).unwrap();
        assert_eq!(r.time.to_bits(), s.time.to_bits());
        assert_eq!(r.series.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), s.series.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
        assert_eq!(r.rng, s.rng);
    }

    #[test]
    fn truncated_and_damaged_files_are_refused() {
        let bytes = Sections::of(&[&sample()]).to_bytes();
        let p = Path::new("run/checkpoint.bin");
        for cut in [1, 7, 8, 12, bytes.len() / 2, bytes.len() - 1] {
            let e = Sections::from_bytes(p, &bytes[..bytes.len() - cut]).unwrap_err().to_string();
            assert!(e.starts_with("run/checkpoint.bin: ") && (e.contains("truncated") || e.contains("not a spoutlab checkpoint")), "cut {cut}: {e}");
        }
        for at in [9, 20, bytes.len() / 2, bytes.len() - TRAILER - 1] {
            let mut b = bytes.clone();
            b[at] ^= 0x10;
            let e = Sections::from_bytes(p, &b).unwrap_err().to_string();
            assert!(e.contains("checksum"), "flip at {at}: {e}");
        }
        let mut r = Stage::default();
        let e = Sections::default().restore(p, &mut [&mut r]).unwrap_err().to_string();
        assert!(e.contains("stage: section missing"), "{e}");
    }
}
