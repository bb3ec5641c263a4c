//! [`ScaleDistribution`]: how one randomized parameter's scale factor is drawn at each
//! reset. In a config file a bare number is the relative half-width of a uniform factor
//! (`mass = 0.1`: `1 + u`, `u ∈ [−0.1, 0.1)`); a table names a distribution of the factor
//! itself:
//!
//! ```toml
//! [randomize]
//! mass = { uniform = [0.8, 1.2] }
//! thrust_coeff = { normal = { mean = 1.0, std = 0.05 }, clip = [0.9, 1.1] }
//! drag = { log-uniform = [0.5, 2.0] }
//! ```
//!
//! Every draw is keyed by (seed, drone id, episode, stream) on the counter-based
//! generator of [`crate::rng`].

use crate::error::{check_finite, Error, Result};
use crate::rng;
use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The largest `|z|` [`rng::normal`] can return: Box–Muller with `u₁ ≥ 2⁻²⁴` gives
/// `√(−2 ln 2⁻²⁴) = √(48 ln 2) ≈ 5.77`. A normal factor without `clip` stays in
/// `mean ± NORMAL_MAX_Z · std`.
pub const NORMAL_MAX_Z: f32 = 5.768_3;

/// Offset of the normal draws' streams: parameter stream `s` draws its normal sample as
/// [`rng::normal`] on stream `NORMAL_STREAM_OFFSET + s` (uniform streams `2 (32 + s)` and
/// `2 (32 + s) + 1`), apart from the uniform streams of an episode start.
pub const NORMAL_STREAM_OFFSET: u32 = 32;

/// The distribution of one parameter's scale factor (the parameter is its nominal value
/// times the factor), drawn per drone and per episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScaleDistribution {
    /// `1 + f u`, `u` uniform in `[−1, 1)`: a relative half-width `f` in `[0, 1)` (0 =
    /// off). A bare number in config files.
    Fraction(f32),
    /// Uniform in `[low, high)`: `{ uniform = [low, high] }`.
    Uniform([f32; 2]),
    /// Normal: `{ normal = { mean = m, std = s } }`, optionally `clip = [low, high]`
    /// (clamped into it; it must contain the mean).
    Normal {
        /// Mean factor.
        mean: f32,
        /// Standard deviation of the factor.
        std: f32,
        /// Bounds the factor is clamped to.
        clip: Option<[f32; 2]>,
    },
    /// Log-uniform in `[low, high)`: `ln` of the factor uniform in `[ln low, ln high)`;
    /// `{ log-uniform = [low, high] }`.
    LogUniform([f32; 2]),
}

impl Default for ScaleDistribution {
    fn default() -> Self {
        ScaleDistribution::Fraction(0.0)
    }
}

impl From<f32> for ScaleDistribution {
    /// A bare number: the uniform relative half-width.
    fn from(half_width: f32) -> Self {
        ScaleDistribution::Fraction(half_width)
    }
}

impl ScaleDistribution {
    /// False only for the bare 0 (the parameter is not randomized).
    pub fn is_on(&self) -> bool {
        *self != ScaleDistribution::Fraction(0.0)
    }

    /// The factor for drone `id`'s episode `episode` on `stream` (a uniform stream; the
    /// normal draws use `NORMAL_STREAM_OFFSET + stream`).
    pub fn factor(&self, seed: u64, id: u32, episode: u32, stream: u32) -> f32 {
        let u = || rng::uniform(seed, id, episode, stream);
        match *self {
            ScaleDistribution::Fraction(half) => 1.0 + half * (2.0 * u() - 1.0),
            ScaleDistribution::Uniform([lo, hi]) => lo + (hi - lo) * u(),
            ScaleDistribution::LogUniform([lo, hi]) => {
                let (a, b) = ((lo as f64).ln(), (hi as f64).ln());
                ((a + (b - a) * u() as f64).exp() as f32).clamp(lo, hi)
            }
            ScaleDistribution::Normal { mean, std, clip } => {
                let x = mean + std * rng::normal(seed, id, episode, NORMAL_STREAM_OFFSET + stream);
                clip.map_or(x, |[lo, hi]| x.clamp(lo, hi))
            }
        }
    }

    /// The smallest and largest factor it can draw.
    pub fn support(&self) -> [f32; 2] {
        match *self {
            ScaleDistribution::Fraction(half) => [1.0 - half, 1.0 + half],
            ScaleDistribution::Uniform(r) | ScaleDistribution::LogUniform(r) => r,
            ScaleDistribution::Normal { clip: Some(c), .. } => c,
            ScaleDistribution::Normal { mean, std, clip: None } => {
                [mean - NORMAL_MAX_Z * std, mean + NORMAL_MAX_Z * std]
            }
        }
    }

    /// Checks the numbers (errors name `field`, e.g. `env.randomize.mass.normal.std`) and
    /// that every factor it can draw is positive.
    pub fn validate(&self, field: &str) -> Result<()> {
        let range = |name: &str, [lo, hi]: [f32; 2]| -> Result<()> {
            check_finite(format!("{field}.{name}[0]"), lo)?;
            check_finite(format!("{field}.{name}[1]"), hi)?;
            if lo <= 0.0 {
                return Err(Error::invalid(format!("{field}.{name}[0]"), lo, "a positive scale factor"));
            }
            if hi < lo {
                return Err(Error::invalid(format!("{field}.{name}[1]"), hi, format!("at least the low end ({lo})")));
            }
            Ok(())
        };
        match *self {
            ScaleDistribution::Fraction(half) => {
                check_finite(field, half)?;
                if !(0.0..1.0).contains(&half) {
                    return Err(Error::invalid(field, half, "a relative half-width in [0, 1)"));
                }
            }
            ScaleDistribution::Uniform(r) => range("uniform", r)?,
            ScaleDistribution::LogUniform(r) => range("log-uniform", r)?,
            ScaleDistribution::Normal { mean, std, clip } => {
                check_finite(format!("{field}.normal.mean"), mean)?;
                check_finite(format!("{field}.normal.std"), std)?;
                if std < 0.0 {
                    return Err(Error::invalid(format!("{field}.normal.std"), std, "a standard deviation >= 0"));
                }
                match clip {
                    Some(c) => {
                        range("clip", c)?;
                        if mean < c[0] || mean > c[1] {
                            return Err(Error::invalid(
                                format!("{field}.clip"),
                                format!("[{}, {}]", c[0], c[1]),
                                format!("a range containing the mean ({mean})"),
                            ));
                        }
                    }
                    None => {
                        let low = mean - NORMAL_MAX_Z * std;
                        if low <= 0.0 {
                            return Err(Error::invalid(
                                format!("{field}.normal"),
                                format!("mean {mean}, std {std}"),
                                format!(
                                    "factors that stay positive: mean − {NORMAL_MAX_Z} std is {low}; add a `clip` or \
                                     lower the std"
                                ),
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// The table form, as written in config files.
#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct Table {
    uniform: Option<[f32; 2]>,
    normal: Option<NormalTable>,
    log_uniform: Option<[f32; 2]>,
    clip: Option<[f32; 2]>,
}

#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct NormalTable {
    mean: f32,
    std: f32,
}

impl Serialize for ScaleDistribution {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match *self {
            ScaleDistribution::Fraction(half) => s.serialize_f32(half),
            ScaleDistribution::Uniform(r) => {
                let mut m = s.serialize_map(Some(1))?;
                m.serialize_entry("uniform", &r)?;
                m.end()
            }
            ScaleDistribution::LogUniform(r) => {
                let mut m = s.serialize_map(Some(1))?;
                m.serialize_entry("log-uniform", &r)?;
                m.end()
            }
            ScaleDistribution::Normal { mean, std, clip } => {
                let mut m = s.serialize_map(Some(1 + clip.is_some() as usize))?;
                m.serialize_entry("normal", &NormalTable { mean, std })?;
                if let Some(c) = clip {
                    m.serialize_entry("clip", &c)?;
                }
                m.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for ScaleDistribution {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        d.deserialize_any(ScaleVisitor)
    }
}

struct ScaleVisitor;

impl<'de> Visitor<'de> for ScaleVisitor {
    type Value = ScaleDistribution;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(
            "a relative half-width (a number) or a table with one of `uniform = [low, high]`, \
             `normal = { mean, std }` (and optionally `clip = [low, high]`), `log-uniform = [low, high]`",
        )
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<Self::Value, E> {
        Ok(ScaleDistribution::Fraction(v as f32))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<Self::Value, E> {
        Ok(ScaleDistribution::Fraction(v as f32))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<Self::Value, E> {
        Ok(ScaleDistribution::Fraction(v as f32))
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> std::result::Result<Self::Value, A::Error> {
        let t = Table::deserialize(de::value::MapAccessDeserializer::new(map))?;
        if t.clip.is_some() && t.normal.is_none() {
            return Err(de::Error::custom("`clip` goes only with `normal`"));
        }
        match (t.uniform, t.normal, t.log_uniform) {
            (Some(r), None, None) => Ok(ScaleDistribution::Uniform(r)),
            (None, Some(n), None) => Ok(ScaleDistribution::Normal { mean: n.mean, std: n.std, clip: t.clip }),
            (None, None, Some(r)) => Ok(ScaleDistribution::LogUniform(r)),
            _ => Err(de::Error::custom(
                "expected exactly one of `uniform`, `normal`, `log-uniform` in a randomization table",
            )),
        }
    }
}
