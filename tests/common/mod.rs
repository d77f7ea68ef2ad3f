//! Shared helpers for the DEM tests.
#![allow(dead_code)]

use spoutlab::config::case::{PairLaw, TangentialRule, TangentialStiffness};

pub fn law(e_n: f64, e_t: f64, mu: f64, k_n: f64, matched: bool) -> PairLaw {
    PairLaw { e_n, e_t, mu, k_n, k_t: Some(TangentialStiffness::Named(if matched { TangentialRule::Matched } else { TangentialRule::TwoSevenths })) }
}
