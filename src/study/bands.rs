//! The bands of a study (SPEC 5.5): at each sample of the band grid, the mean and the
//! 5/50/95% quantiles of e = y - y_d, each x_i and u over the members still running, and
//! their CSV form.

use std::collections::BTreeMap;

use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, RefBuilder, Schema, Type};
use utoipa::openapi::RefOr;
use utoipa::{PartialSchema, ToSchema};

use crate::csv::{field, format_number};

/// One quantity's band over the grid; NaN (null in JSON) where no member was running.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Band {
    /// The mean over the members running at each grid sample.
    #[serde(deserialize_with = "nan_for_null")]
    #[schema(value_type = Vec<Option<f64>>)]
    pub mean: Vec<f64>,
    /// The 5% quantile.
    #[serde(deserialize_with = "nan_for_null")]
    #[schema(value_type = Vec<Option<f64>>)]
    pub q05: Vec<f64>,
    /// The median.
    #[serde(deserialize_with = "nan_for_null")]
    #[schema(value_type = Vec<Option<f64>>)]
    pub q50: Vec<f64>,
    /// The 95% quantile.
    #[serde(deserialize_with = "nan_for_null")]
    #[schema(value_type = Vec<Option<f64>>)]
    pub q95: Vec<f64>,
}

/// The bands of one variant. In JSON: `t`, `members`, `e`, `u` and one key `x1` .. `xn` per
/// state.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "BandsFields")]
pub struct Bands {
    /// The time [s] of each grid sample.
    pub t: Vec<f64>,
    /// The members still running at each grid sample.
    pub members: Vec<usize>,
    /// The tracking error e = y - y_d.
    pub e: Band,
    /// The states x_1 .. x_n.
    pub x: Vec<Band>,
    /// The plant input u.
    pub u: Band,
    /// The mean square of z_1 = e over the members running at each grid sample: the
    /// mean-square band of Definition 2 (SPEC 6.4).
    pub z1_ms: Vec<f64>,
}

/// [`Bands`] as its JSON keys.
#[derive(Deserialize)]
struct BandsFields {
    t: Vec<f64>,
    members: Vec<usize>,
    e: Band,
    u: Band,
    #[serde(default, deserialize_with = "nan_for_null")]
    z1_ms: Vec<f64>,
    #[serde(flatten)]
    states: BTreeMap<String, Band>,
}

impl TryFrom<BandsFields> for Bands {
    type Error = String;

    fn try_from(mut fields: BandsFields) -> Result<Bands, String> {
        let n = fields.states.len();
        let x = (1..=n)
            .map(|i| {
                fields
                    .states
                    .remove(&format!("x{i}"))
                    .ok_or_else(|| format!("bands of {n} states without `x{i}`"))
            })
            .collect::<Result<_, _>>()?;
        Ok(Bands {
            t: fields.t,
            members: fields.members,
            e: fields.e,
            x,
            u: fields.u,
            z1_ms: fields.z1_ms,
        })
    }
}

impl Bands {
    /// The bands' quantities with their names, in the CSV's order: e, x1 .. xn, u.
    pub fn named(&self) -> Vec<(String, &Band)> {
        let mut named = vec![("e".to_string(), &self.e)];
        named.extend(
            self.x
                .iter()
                .enumerate()
                .map(|(i, band)| (format!("x{}", i + 1), band)),
        );
        named.push(("u".to_string(), &self.u));
        named
    }

    /// Reduces the band values of the members of one variant. Each member's `values` are
    /// point-major, `t.len() x (n + 2)` of e, x1..xn, u, NaN after the member ended.
    pub fn of(t: &[f64], n: usize, members: &[&[f32]]) -> Bands {
        let columns = n + 2;
        let points = t.len();
        let mut alive = vec![0usize; points];
        let mut values = Vec::with_capacity(members.len());
        let mut bands: Vec<Band> = (0..columns)
            .map(|c| {
                let mut band = Band {
                    mean: Vec::with_capacity(points),
                    q05: Vec::with_capacity(points),
                    q50: Vec::with_capacity(points),
                    q95: Vec::with_capacity(points),
                };
                for (p, alive) in alive.iter_mut().enumerate() {
                    values.clear();
                    values.extend(
                        members
                            .iter()
                            .map(|member| member[p * columns + c] as f64)
                            .filter(|v| v.is_finite()),
                    );
                    // The count of the last column (u) is the one kept.
                    *alive = values.len();
                    if values.is_empty() {
                        for series in [&mut band.mean, &mut band.q05, &mut band.q50, &mut band.q95]
                        {
                            series.push(f64::NAN);
                        }
                        continue;
                    }
                    let mean = values.iter().sum::<f64>() / values.len() as f64;
                    values.sort_by(f64::total_cmp);
                    band.mean.push(mean);
                    band.q05.push(quantile(&values, 0.05));
                    band.q50.push(quantile(&values, 0.50));
                    band.q95.push(quantile(&values, 0.95));
                }
                band
            })
            .collect();
        let u = bands.pop().expect("the u column");
        let x = bands.split_off(1);
        let e = bands.pop().expect("the e column");
        let z1_ms = z1_mean_square(points, columns, members);
        Bands {
            t: t.to_vec(),
            members: alive,
            e,
            x,
            u,
            z1_ms,
        }
    }
}

impl Serialize for Bands {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        #[serde(untagged)]
        enum Entry<'a> {
            Times(&'a [f64]),
            Members(&'a [usize]),
            Band(&'a Band),
        }
        let mut entries: Vec<(String, Entry)> = self
            .named()
            .into_iter()
            .map(|(name, band)| (name, Entry::Band(band)))
            .collect();
        entries.push(("t".into(), Entry::Times(&self.t)));
        entries.push(("members".into(), Entry::Members(&self.members)));
        entries.push(("z1_ms".into(), Entry::Times(&self.z1_ms)));
        // Alphabetical, as a JSON map orders them: e, members, t, u, x1, x10, x2 ...
        entries.sort_by(|a, b| a.0.cmp(&b.0));
        let mut map = serializer.serialize_map(Some(entries.len()))?;
        for (name, entry) in &entries {
            map.serialize_entry(name, entry)?;
        }
        map.end()
    }
}

impl PartialSchema for Bands {
    fn schema() -> RefOr<Schema> {
        let band = |description: &str| -> RefOr<Schema> {
            RefBuilder::new()
                .ref_location_from_schema_name(Band::name())
                .description(Some(description))
                .into()
        };
        let series = |item: Type, description: &str| -> RefOr<Schema> {
            ArrayBuilder::new()
                .items(ObjectBuilder::new().schema_type(item))
                .description(Some(description))
                .into()
        };
        ObjectBuilder::new()
            .schema_type(Type::Object)
            .description(Some(
                "The bands of one variant on the band grid; besides the keys listed, one band \
                 `x1` .. `xn` per state.",
            ))
            .property(
                "t",
                series(Type::Number, "The time [s] of each grid sample."),
            )
            .required("t")
            .property(
                "members",
                series(
                    Type::Integer,
                    "The members still running at each grid sample.",
                ),
            )
            .required("members")
            .property("e", band("The tracking error e = y - y_d."))
            .required("e")
            .property("u", band("The plant input u."))
            .required("u")
            .property(
                "z1_ms",
                series(
                    Type::Number,
                    "The mean of z_1^2 over the members running at each grid sample (SPEC 6.4); \
                     null where none runs.",
                ),
            )
            .required("z1_ms")
            .additional_properties(Some(band("The state x_i, under the key `xi`.")))
            .into()
    }
}

impl ToSchema for Bands {
    fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
        schemas.push((Band::name().into(), Band::schema()));
    }
}

/// The mean of z_1^2 = e^2 over the members running at each of `points` grid samples
/// (members point-major, `columns` values a point, e first); NaN where none runs.
pub(super) fn z1_mean_square(points: usize, columns: usize, members: &[&[f32]]) -> Vec<f64> {
    (0..points)
        .map(|p| {
            let (mut sum, mut count) = (0.0, 0usize);
            for member in members {
                let e = f64::from(member[p * columns]);
                if e.is_finite() {
                    sum += e * e;
                    count += 1;
                }
            }
            if count == 0 {
                f64::NAN
            } else {
                sum / count as f64
            }
        })
        .collect()
}

/// The p-quantile of sorted values, linear between order statistics (Hyndman-Fan type 7).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Reads an array of numbers in which null stands for NaN (how JSON writes NaN).
fn nan_for_null<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Vec<f64>, D::Error> {
    let values = Vec::<Option<f64>>::deserialize(deserializer)?;
    Ok(values.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// The bands as CSV: variant, t, members, then mean/q05/q50/q95 of e, x1..xn, u; one row
/// per variant and grid sample, variants in the order of their names.
pub fn bands_csv(bands: &BTreeMap<String, Bands>) -> String {
    let mut text = String::new();
    let Some(first) = bands.values().next() else {
        return text;
    };
    let mut header = vec!["variant".to_string(), "t".into(), "members".into()];
    for (name, _) in first.named() {
        header.extend(["mean", "q05", "q50", "q95"].map(|q| format!("{name}_{q}")));
    }
    text.push_str(&header.join(","));
    text.push('\n');
    for (variant, band) in bands {
        let named = band.named();
        for (p, &time) in band.t.iter().enumerate() {
            let mut line = format!(
                "{},{},{}",
                field(variant),
                format_number(time),
                format_number(band.members[p] as f64)
            );
            for (_, quantity) in &named {
                for series in [&quantity.mean, &quantity.q05, &quantity.q50, &quantity.q95] {
                    line.push(',');
                    line.push_str(&format_number(series[p]));
                }
            }
            line.push('\n');
            text.push_str(&line);
        }
    }
    text
}
