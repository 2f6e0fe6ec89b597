//! The statistics of a study (SPEC 5.5) as types: per variant, per metric, the mean with
//! its Student-t interval, the spread and the range; the probabilities of how members ended
//! with Wilson intervals; and the paired differences between variants.
//!
//! Every object serialises with its keys in alphabetical order, as the statistics did when
//! they were built as JSON maps: stored statistics and the API's bytes stay the same.

use std::collections::BTreeMap;

use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, RefBuilder, Schema, Type};
use utoipa::openapi::RefOr;
use utoipa::{PartialSchema, ToSchema};

use super::bands::Bands;
use super::metrics::Metric;

/// The statistics of a study over the members that finished.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Statistics {
    /// Per variant, the mean and 5/50/95% quantiles of e = y - y_d, each x_i and u at each
    /// sample of the band grid. Only in the final statistics, and left out of listings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bands: Option<BTreeMap<String, Bands>>,
    /// Every pair of variants (a before b in the order `base`, then the `compare` names),
    /// a minus b, paired member by member.
    pub differences: Vec<Difference>,
    /// Members asked for (per variant).
    pub requested_runs: usize,
    /// Members whose every variant finished, over which the statistics are taken.
    pub runs: usize,
    /// The statistics of each variant by name: `base` and the `compare` names.
    pub variants: BTreeMap<String, VariantStatistics>,
}

/// Mean, standard deviation, Student-t 95% interval, min and max of a metric over the
/// members that have it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct MetricSummary {
    /// Student-t 95% interval of the mean; null for fewer than two members.
    #[serde(default, deserialize_with = "interval_or_nan")]
    pub ci95: Option<[f64; 2]>,
    /// The largest value; null without members.
    pub max: Option<f64>,
    /// The mean; null without members.
    pub mean: Option<f64>,
    /// The smallest value; null without members.
    pub min: Option<f64>,
    /// Members that have the metric.
    pub n: usize,
    /// Sample standard deviation (0 for one member); null without members.
    pub sd: Option<f64>,
}

impl MetricSummary {
    /// The summary of a sample.
    pub fn of(values: &[f64]) -> MetricSummary {
        let n = values.len();
        if n == 0 {
            return MetricSummary {
                ci95: None,
                max: None,
                mean: None,
                min: None,
                n,
                sd: None,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (sd, ci95) = if n >= 2 {
            let variance =
                values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
            let sd = variance.sqrt();
            let half = student_t_975(n - 1) * sd / (n as f64).sqrt();
            (sd, Some([mean - half, mean + half]))
        } else {
            (0.0, None)
        };
        MetricSummary {
            ci95,
            max: Some(max),
            mean: Some(mean),
            min: Some(min),
            n,
            sd: Some(sd),
        }
    }
    /// The same summary with its interval cut to [lo, hi], the range every value lies in:
    /// the cut interval still holds the mean with at least 95 % confidence.
    pub fn within(self, lo: f64, hi: f64) -> MetricSummary {
        MetricSummary {
            ci95: self.ci95.map(|[a, b]| [a.clamp(lo, hi), b.clamp(lo, hi)]),
            ..self
        }
    }
}

/// Mean, standard deviation and Student-t 95% interval of a paired difference a - b over
/// the members where both variants have the metric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct DifferenceSummary {
    /// Student-t 95% interval of the mean difference; null for fewer than two pairs.
    #[serde(default, deserialize_with = "interval_or_nan")]
    pub ci95: Option<[f64; 2]>,
    /// The mean difference; null without pairs.
    pub mean: Option<f64>,
    /// Members where both variants have the metric.
    pub n: usize,
    /// Standard deviation of the differences (0 for one pair); null without pairs.
    pub sd: Option<f64>,
}

impl DifferenceSummary {
    /// The summary of the paired differences.
    pub fn of(differences: &[f64]) -> DifferenceSummary {
        let summary = MetricSummary::of(differences);
        DifferenceSummary {
            ci95: summary.ci95,
            mean: summary.mean,
            n: summary.n,
            sd: summary.sd,
        }
    }
}

/// A proportion k/n with its 95% Wilson score interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Proportion {
    /// Wilson score 95% interval; null without members.
    #[serde(default, deserialize_with = "interval_or_nan")]
    pub ci95: Option<[f64; 2]>,
    /// Members with the event.
    pub k: usize,
    /// Members.
    pub n: usize,
    /// k / n; null without members.
    pub p: Option<f64>,
}

impl Proportion {
    /// k of n.
    pub fn of(k: usize, n: usize) -> Proportion {
        match wilson(k, n) {
            Some((p, lo, hi)) => Proportion {
                ci95: Some([lo, hi]),
                k,
                n,
                p: Some(p),
            },
            None => Proportion {
                ci95: None,
                k,
                n,
                p: None,
            },
        }
    }
}

/// Reads an interval whose non-finite ends were written as `null` (serde_json writes NaN
/// and ±inf so, e.g. the interval of a mean that overflowed): such an end is NaN. A field
/// of its own, since the metrics are read from serde's buffer (`flatten`, `untagged`),
/// past the store's reading of `null` as NaN.
fn interval_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
    let ends: Option<[Option<f64>; 2]> = Option::deserialize(d)?;
    Ok(ends.map(|[lo, hi]| [lo.unwrap_or(f64::NAN), hi.unwrap_or(f64::NAN)]))
}

/// The statistics of one metric: one object for a scalar metric, an array over the
/// channels (i = 1, 2, ...) for a per-channel one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Channels<T> {
    Scalar(T),
    PerChannel(Vec<T>),
}

impl<T> Channels<T> {
    /// The statistics of a scalar metric; None for a per-channel one.
    pub fn scalar(&self) -> Option<&T> {
        match self {
            Channels::Scalar(value) => Some(value),
            Channels::PerChannel(_) => None,
        }
    }

    /// The statistics of channel `i` (0-based) of a per-channel metric.
    pub fn channel(&self, i: usize) -> Option<&T> {
        match self {
            Channels::Scalar(_) => None,
            Channels::PerChannel(values) => values.get(i),
        }
    }
}

/// One value per metric, from `value(m)` for each entry m of `metrics` (a metric and, for a
/// per-channel one, its channel); the channels of a metric follow each other in `metrics`.
pub fn per_metric<T>(
    metrics: &[(Metric, Option<usize>)],
    mut value: impl FnMut(usize) -> T,
) -> BTreeMap<Metric, Channels<T>> {
    let mut out = BTreeMap::new();
    for (m, &(metric, channel)) in metrics.iter().enumerate() {
        let v = value(m);
        match channel {
            None => {
                out.insert(metric, Channels::Scalar(v));
            }
            Some(_) => match out
                .entry(metric)
                .or_insert_with(|| Channels::PerChannel(Vec::new()))
            {
                Channels::PerChannel(values) => values.push(v),
                Channels::Scalar(_) => unreachable!("a metric is scalar or per channel"),
            },
        }
    }
    out
}

/// The statistics of one variant: every metric of [`Metric`] by its name, and how the
/// members ended.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct VariantStatistics {
    /// The statistics of each metric, keyed by its name.
    #[serde(flatten)]
    pub metrics: BTreeMap<Metric, Channels<MetricSummary>>,
    /// Members that ended because some |z_i| reached kb_i.
    pub p_barrier_crossed: Proportion,
    /// Members that ran to t_end.
    pub p_completed: Proportion,
    /// Members in which a value became non-finite.
    pub p_diverged: Proportion,
    /// Members with some |x_i| >= kc_i at some step, whether they stopped there or not.
    pub p_state_violation: Proportion,
    /// Members that settled: |z_1| inside the band for the dwell at the end (SPEC 6.4).
    pub p_settled: Proportion,
    /// Settling in mean square (Definition 2 of the paper, SPEC 6.4): the first band-grid
    /// time after which the mean of z_1^2 over the members stays below band^2; null when
    /// it does not by t_end, or when members ended before t_end.
    #[serde(default)]
    pub ms_settling_time: Option<f64>,
    /// Members by how they ended (`completed`, `barrier_crossed`, ...); endings that no
    /// member had are left out.
    pub status_counts: BTreeMap<String, usize>,
}

/// The names and descriptions of the fields of [`VariantStatistics`] beside the metrics.
const OUTCOMES: [(&str, &str); 6] = [
    (
        "p_barrier_crossed",
        "Members that ended because some |z_i| reached kb_i.",
    ),
    ("p_completed", "Members that ran to t_end."),
    ("p_diverged", "Members in which a value became non-finite."),
    (
        "p_state_violation",
        "Members with some |x_i| >= kc_i at some step, whether they stopped there or not.",
    ),
    (
        "p_settled",
        "Members that settled: |z_1| inside the band for the dwell at the end (SPEC 6.4).",
    ),
    (
        "status_counts",
        "Members by how they ended (`completed`, `barrier_crossed`, ...); endings that no \
         member had are left out.",
    ),
];

impl VariantStatistics {
    /// The statistics of a metric.
    pub fn metric(&self, metric: Metric) -> Option<&Channels<MetricSummary>> {
        self.metrics.get(&metric)
    }
}

impl Serialize for VariantStatistics {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        #[serde(untagged)]
        enum Entry<'a> {
            Metric(&'a Channels<MetricSummary>),
            Proportion(&'a Proportion),
            Counts(&'a BTreeMap<String, usize>),
            Time(Option<f64>),
        }
        let [barrier_crossed, completed, diverged, state_violation, settled, counts] =
            OUTCOMES.map(|o| o.0);
        let mut entries: Vec<(&str, Entry)> = self
            .metrics
            .iter()
            .map(|(metric, value)| (metric.name(), Entry::Metric(value)))
            .collect();
        entries.extend([
            (barrier_crossed, Entry::Proportion(&self.p_barrier_crossed)),
            (completed, Entry::Proportion(&self.p_completed)),
            (diverged, Entry::Proportion(&self.p_diverged)),
            (state_violation, Entry::Proportion(&self.p_state_violation)),
            (settled, Entry::Proportion(&self.p_settled)),
            (counts, Entry::Counts(&self.status_counts)),
            ("ms_settling_time", Entry::Time(self.ms_settling_time)),
        ]);
        entries.sort_by_key(|(name, _)| *name);
        let mut map = serializer.serialize_map(Some(entries.len()))?;
        for (name, entry) in &entries {
            map.serialize_entry(name, entry)?;
        }
        map.end()
    }
}

/// A paired difference between two variants, a minus b, member by member on common
/// Brownian paths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Difference {
    /// The first variant.
    pub a: String,
    /// The second variant.
    pub b: String,
    /// The difference of each metric, keyed by its name.
    #[serde(flatten)]
    pub metrics: BTreeMap<Metric, Channels<DifferenceSummary>>,
}

impl Difference {
    /// The difference of a metric.
    pub fn metric(&self, metric: Metric) -> Option<&Channels<DifferenceSummary>> {
        self.metrics.get(&metric)
    }
}

/// A reference to the schema of `T`, with a description.
fn reference<T: ToSchema>(description: &str) -> RefOr<Schema> {
    RefBuilder::new()
        .ref_location_from_schema_name(T::name())
        .description(Some(description))
        .into()
}

/// An object with one property per metric (an object or an array over the channels of
/// `T`), plus `extra`. Every property is required but a per-channel metric that can have no
/// channel (alpha of a first-order plant), which is then left out.
fn metrics_object<T: ToSchema>(
    description: &str,
    extra: Vec<(&str, RefOr<Schema>)>,
) -> RefOr<Schema> {
    let mut object = ObjectBuilder::new()
        .schema_type(Type::Object)
        .description(Some(description));
    for (name, schema) in extra {
        object = object.property(name, schema).required(name);
    }
    for metric in Metric::ALL {
        let schema = if metric.shape().channels(1).is_none() {
            reference::<T>(metric.description())
        } else {
            ArrayBuilder::new()
                .items(RefBuilder::new().ref_location_from_schema_name(T::name()))
                .description(Some(format!(
                    "{} One entry per channel.",
                    metric.description()
                )))
                .into()
        };
        object = object.property(metric.name(), schema);
        if metric.shape().channels(1) != Some(0) {
            object = object.required(metric.name());
        }
    }
    object.into()
}

impl PartialSchema for VariantStatistics {
    fn schema() -> RefOr<Schema> {
        let mut extra: Vec<(&str, RefOr<Schema>)> = OUTCOMES[..5]
            .iter()
            .map(|&(name, description)| (name, reference::<Proportion>(description)))
            .collect();
        extra.push((
            "ms_settling_time",
            ObjectBuilder::new()
                .schema_type(utoipa::openapi::schema::SchemaType::from_iter([
                    Type::Number,
                    Type::Null,
                ]))
                .description(Some(
                    "Settling in mean square (SPEC 6.4): the first band-grid time [s] after \
                     which the mean of z_1^2 over the members stays below band^2; null when it \
                     does not by t_end or members ended early.",
                ))
                .into(),
        ));
        let (name, description) = OUTCOMES[5];
        extra.push((
            name,
            ObjectBuilder::new()
                .schema_type(Type::Object)
                .additional_properties(Some(
                    ObjectBuilder::new()
                        .schema_type(Type::Integer)
                        .minimum(Some(0)),
                ))
                .description(Some(description))
                .into(),
        ));
        metrics_object::<MetricSummary>(
            "The statistics of one variant: every metric by its name (an object, or an array \
             over the channels), and how the members ended.",
            extra,
        )
    }
}

impl ToSchema for VariantStatistics {
    fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
        schemas.push((MetricSummary::name().into(), MetricSummary::schema()));
        schemas.push((Proportion::name().into(), Proportion::schema()));
    }
}

impl PartialSchema for Difference {
    fn schema() -> RefOr<Schema> {
        let name = |description: &str| -> RefOr<Schema> {
            ObjectBuilder::new()
                .schema_type(Type::String)
                .description(Some(description))
                .into()
        };
        metrics_object::<DifferenceSummary>(
            "A paired difference between two variants, a minus b, member by member on common \
             Brownian paths: every metric by its name.",
            vec![
                ("a", name("The first variant.")),
                ("b", name("The second variant.")),
            ],
        )
    }
}

impl ToSchema for Difference {
    fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
        schemas.push((
            DifferenceSummary::name().into(),
            DifferenceSummary::schema(),
        ));
    }
}

/// The 97.5% quantile of Student's t with `df` degrees of freedom: a table up to 30, then
/// the Cornish-Fisher expansion about the normal quantile (error below 1e-6 there).
pub fn student_t_975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706205, 4.302653, 3.182446, 2.776445, 2.570582, 2.446912, 2.364624, 2.306004, 2.262157,
        2.228139, 2.200985, 2.178813, 2.160369, 2.144787, 2.131450, 2.119905, 2.109816, 2.100922,
        2.093024, 2.085963, 2.079614, 2.073873, 2.068658, 2.063899, 2.059539, 2.055529, 2.051831,
        2.048407, 2.045230, 2.042272,
    ];
    if df == 0 {
        return f64::NAN;
    }
    if df <= TABLE.len() {
        return TABLE[df - 1];
    }
    let z: f64 = 1.959_963_984_540_054;
    let d = df as f64;
    let z3 = z.powi(3);
    let z5 = z.powi(5);
    let z7 = z.powi(7);
    let z9 = z.powi(9);
    z + (z3 + z) / (4.0 * d)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * d * d)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * d.powi(3))
        + (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z) / (92160.0 * d.powi(4))
}

/// Wilson's score interval at 95%: (p, lo, hi), None for n = 0.
pub fn wilson(k: usize, n: usize) -> Option<(f64, f64, f64)> {
    if n == 0 {
        return None;
    }
    let z: f64 = 1.959_963_984_540_054;
    let n_f = n as f64;
    let p = k as f64 / n_f;
    let denominator = 1.0 + z * z / n_f;
    let centre = (p + z * z / (2.0 * n_f)) / denominator;
    let half = z / denominator * (p * (1.0 - p) / n_f + z * z / (4.0 * n_f * n_f)).sqrt();
    Some((p, (centre - half).max(0.0), (centre + half).min(1.0)))
}
