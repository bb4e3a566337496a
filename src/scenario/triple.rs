//! `[x, y, z]` arrays read strictly: serde's fixed-size array reader takes the first three
//! numbers and ignores the rest, so `center_m = [1, 2, 3, 4]` would load with the 4 dropped.
//! These readers reject any other length, and the parse error names the key.

use serde::de::{Deserialize, Deserializer, Error};

const EXPECTED: &str = "exactly 3 numbers [x, y, z]";

fn three<E: Error>(v: &[f64]) -> Result<[f64; 3], E> {
    <[f64; 3]>::try_from(v).map_err(|_| E::invalid_length(v.len(), &EXPECTED))
}

/// One `[x, y, z]`.
pub fn exact<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    three(&Vec::<f64>::deserialize(d)?)
}

/// A list of `[x, y, z]`.
pub fn exact_vec<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 3]>, D::Error> {
    Vec::<Vec<f64>>::deserialize(d)?
        .iter()
        .map(|v| three(v))
        .collect()
}

/// An optional list of `[x, y, z]` (use with `#[serde(default)]`).
pub fn exact_opt_vec<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 3]>>, D::Error> {
    exact_vec(d).map(Some)
}
