//! The wet stage (`crate::wet`) in a run's checkpoint: section `wet`,
//! the stage's own words (`wet::checkpoint`) stored bit for bit.

use crate::sim::checkpoint::{Checkpoint, Decoder, Encoder};
use crate::wet::Wet;

impl Checkpoint for Wet {
    fn section(&self) -> String {
        "wet".to_string()
    }

    fn save(&self, out: &mut Encoder) {
        let w = self.to_words();
        out.u64(w.len() as u64);
        for x in w {
            out.u64(x);
        }
    }

    fn restore(&mut self, data: &mut Decoder) -> Result<(), String> {
        let n = data.u64()? as usize;
        let words = (0..n).map(|_| data.u64()).collect::<Result<Vec<u64>, String>>()?;
        self.restore_words(&words)
    }
}
