//! The result of a design study (SPEC 6.5), as a job stores and answers it: a sweep's
//! points and fronts, or a tuning run's evaluations, best and validation. It serialises as
//! `{"sweep": {...}}` or `{"tune": {...}}`, the key the result adds.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::sweep::SweepResult;
use super::tune::TuneResult;

/// A sweep's or a tuning run's result, so far while it runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
// One result per job, built once: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
pub enum Design {
    Sweep(SweepResult),
    Tune(TuneResult),
}

impl Design {
    pub fn sweep(&self) -> Option<&SweepResult> {
        match self {
            Design::Sweep(sweep) => Some(sweep),
            Design::Tune(_) => None,
        }
    }

    pub fn tune(&self) -> Option<&TuneResult> {
        match self {
            Design::Tune(tune) => Some(tune),
            Design::Sweep(_) => None,
        }
    }
}
