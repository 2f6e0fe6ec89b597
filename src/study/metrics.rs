//! The metrics of one run that a study reduces to statistics (SPEC 2.6, 5.5): the one list
//! of them, each with its JSON name, its shape, its description and how it is read off a
//! run's summary. Adding a metric is one entry in [`metrics!`] below.

use std::cmp::Ordering;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::sim::{Spec, Summary};

/// How many values a metric has per run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// One value; its statistics are one object.
    Scalar,
    /// One value per state, i = 1..n; its statistics are an array over i.
    PerState,
    /// One value per virtual control alpha_i, i = 1..n-1; an array over i.
    PerVirtualControl,
}

impl Shape {
    /// The number of channels for a plant of order n; None for a scalar.
    pub fn channels(self, n: usize) -> Option<usize> {
        match self {
            Shape::Scalar => None,
            Shape::PerState => Some(n),
            Shape::PerVirtualControl => Some(n.saturating_sub(1)),
        }
    }
}

/// How a metric is read off one run: its summary, its spec and the 0-based channel (0 for
/// a scalar). None where the run has no such value.
type Reading = fn(&Summary, &Spec, usize) -> Option<f64>;

/// Declares [`Metric`] from one entry per metric:
/// `Variant "json_name" Shape "description" |summary, spec, channel| value;`.
macro_rules! metrics {
    ($($variant:ident $name:literal $shape:ident $description:literal $reading:expr;)*) => {
        /// A metric of one run that a study reduces; serialised as its name, which is its
        /// key in the statistics.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
        pub enum Metric {
            $(
                #[doc = $description]
                #[serde(rename = $name)]
                $variant,
            )*
        }

        impl Metric {
            /// Every metric, in the order of this list.
            pub const ALL: &'static [Metric] = &[$(Metric::$variant),*];

            /// The JSON name (`output_index`, ...).
            pub fn name(self) -> &'static str {
                match self {
                    $(Metric::$variant => $name,)*
                }
            }

            /// What the metric measures, with its unit (the schema's description).
            pub fn description(self) -> &'static str {
                match self {
                    $(Metric::$variant => $description,)*
                }
            }

            /// One value per run, or one per channel.
            pub fn shape(self) -> Shape {
                match self {
                    $(Metric::$variant => Shape::$shape,)*
                }
            }

            /// The metric of one run (channel `channel` of a per-channel metric, 0-based);
            /// None where the run has none. Non-finite values count as none.
            pub fn read(self, summary: &Summary, spec: &Spec, channel: usize) -> Option<f64> {
                let reading: Reading = match self {
                    $(Metric::$variant => $reading,)*
                };
                reading(summary, spec, channel).filter(|value| value.is_finite())
            }
        }
    };
}

metrics! {
    OutputIndex "output_index" Scalar "Output Index, eq. (87): sum over samples of (y - y_d)^2." |s, _, _| Some(s.output_index);
    ControlEffortIndex "control_effort_index" Scalar "Control Effort Index, eq. (88): sum over samples of u^2." |s, _, _| Some(s.control_effort_index);
    Ise "ise" Scalar "Integral of squared error: output_index * sample_dt." |s, _, _| Some(s.ise);
    Iae "iae" Scalar "Integral of absolute error: sum over samples of |y - y_d| * sample_dt." |s, _, _| Some(s.iae);
    SettlingTime "settling_time" Scalar "First time [s] after which |z_1| stays below the settling band; over the members that settle." |s, _, _| s.settling_time;
    StateViolationTime "state_violation_time" Scalar "First time [s] with some |x_i| >= kc_i; over the members that violate a constraint." |s, _, _| s.state_violation.as_ref().map(|v| v.time);
    StateViolationDuration "state_violation_duration" Scalar "Total time [s] during which some |x_i| >= kc_i (0 without a violation)." |s, _, _| Some(s.state_violation.as_ref().map_or(0.0, |v| v.duration));
    EndTime "end_time" Scalar "Time [s] at which the run ended: t_end, or the time it ended early." |s, spec, _| Some(s.ended_at.as_ref().map_or(spec.t_end, |e| e.time));
    MaxAbsZ "max_abs_z" PerState "max |z_i| over every step, i = 1..n." |s, _, i| s.max_abs_z.get(i).copied();
    MaxAbsX "max_abs_x" PerState "max |x_i| over every step, i = 1..n." |s, _, i| s.max_abs_x.get(i).copied();
    MinBarrierMargin "min_barrier_margin" PerState "min (kb_i - |z_i|) over every step, i = 1..n." |s, _, i| s.min_barrier_margin.get(i).copied();
    MaxAbsAlpha "max_abs_alpha" PerVirtualControl "Observed max |alpha_i| over every step, i = 1..n-1 (SPEC 2.7)." |s, _, i| s.max_abs_alpha.get(i).copied();
    MaxBlf "max_blf" Scalar "max over control instants of the law's Lyapunov function V: the barrier V = sum_i (1/4) ln(kb_i^4 / (kb_i^4 - z_i^4)) with controller.barrier = \"blf\" (the default), the quartic V = sum_i z_i^4 / 4 with \"none\", 0 with controller.law = \"pid\" (SPEC 2.4, 6.4)." |s, _, _| Some(s.max_blf);
    MinControlGain "min_control_gain" Scalar "min over steps of the control gain d f_n / d u, which Assumption 1 needs > 0 (SPEC 6.4)." |s, _, _| s.min_control_gain;
}

/// Metrics order by name, so that maps keyed by them serialise in the same order as maps
/// keyed by the names.
impl Ord for Metric {
    fn cmp(&self, other: &Metric) -> Ordering {
        self.name().cmp(other.name())
    }
}

impl PartialOrd for Metric {
    fn partial_cmp(&self, other: &Metric) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_metric_serialises_as_its_name_and_is_listed_once() {
        let mut names: Vec<&str> = Metric::ALL.iter().map(|m| m.name()).collect();
        for metric in Metric::ALL {
            assert_eq!(
                serde_json::to_value(metric).unwrap(),
                serde_json::json!(metric.name())
            );
            let back: Metric = serde_json::from_value(serde_json::json!(metric.name())).unwrap();
            assert_eq!(back, *metric);
            assert!(!metric.description().is_empty());
        }
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Metric::ALL.len());
    }
}
