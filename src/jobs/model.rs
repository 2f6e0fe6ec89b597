//! What a job is: its record (status, owner, spec, result), its stored trajectory, and
//! how it ended as the store records it.

use std::sync::Arc;

use uuid::Uuid;

use super::owners::Owner;
use super::status::JobStatus;
use crate::sim::{Spec, SpecInput, Summary, Warning};
use crate::study::convergence::Convergence;
use crate::study::design::Design;
use crate::study::Statistics;

/// What the store knows about one job. The spec is absent in listings.
#[derive(Debug, Clone, PartialEq)]
pub struct JobRecord {
    pub id: Uuid,
    pub status: JobStatus,
    pub preset: Option<String>,
    /// Milliseconds since the Unix epoch.
    pub created_at: i64,
    pub started_at: Option<i64>,
    pub finished_at: Option<i64>,
    pub spec: Option<Arc<SpecInput>>,
    pub warnings: Vec<Warning>,
    pub t_end: f64,
    pub summary: Option<Summary>,
    pub statistics: Option<Statistics>,
    /// The result of a convergence study (SPEC 6.3).
    pub convergence: Option<Convergence>,
    /// The result of a sweep or a tuning run (SPEC 6.5); absent in listings.
    pub design: Option<Design>,
    pub error: Option<String>,
    pub attempts: u32,
    /// Samples computed so far.
    pub samples: u64,
    /// Time of the last computed sample.
    pub last_t: Option<f64>,
    /// Ensemble members done and asked for, for ensemble jobs.
    pub runs: Option<(usize, usize)>,
    /// What kind of ensemble the job is; None for a single run.
    pub ensemble: Option<EnsembleInfo>,
    /// Who submitted it (SPEC 6.6); None without `--auth`.
    pub owner: Option<crate::jobs::owners::Owner>,
    /// The replica that ran it, or runs it: host and process id (SPEC 6.7).
    pub runner: Option<String>,
    /// For a finished study: how many items (members, or runs) each replica ran.
    pub runners: Option<std::collections::BTreeMap<String, u64>>,
}

impl JobRecord {
    /// A job `id` created at `created_at`, queued, with nothing else known yet: the one
    /// place a record is written out field by field (the others set what they know on it).
    pub fn new(id: Uuid, created_at: i64, t_end: f64) -> JobRecord {
        JobRecord {
            id,
            status: JobStatus::Queued,
            preset: None,
            created_at,
            started_at: None,
            finished_at: None,
            spec: None,
            warnings: Vec::new(),
            t_end,
            summary: None,
            statistics: None,
            convergence: None,
            design: None,
            error: None,
            attempts: 0,
            samples: 0,
            last_t: None,
            runs: None,
            ensemble: None,
            owner: None,
            runner: None,
            runners: None,
        }
    }

    /// A new job of a checked spec, queued now.
    pub fn submitted(spec: &Spec, preset: Option<String>, owner: Option<Owner>) -> JobRecord {
        JobRecord {
            preset,
            spec: Some(Arc::new(spec.input.clone())),
            warnings: spec.warnings.clone(),
            ensemble: EnsembleInfo::of(spec),
            owner,
            ..JobRecord::new(Uuid::new_v4(), super::now_ms(), spec.t_end)
        }
    }
}

/// The kind of an ensemble or comparison job, known from its submission on.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct EnsembleInfo {
    /// Members per variant (1 for a comparison without `ensemble`).
    pub runs: usize,
    /// Variant names in order: `base`, then the `compare` names.
    pub variants: Vec<String>,
}

impl EnsembleInfo {
    /// What kind of ensemble `spec` describes; None for a single run.
    pub fn of(spec: &Spec) -> Option<EnsembleInfo> {
        spec.is_ensemble().then(|| EnsembleInfo {
            runs: spec.member_count(),
            variants: spec.variant_names(),
        })
    }
}

/// A stored trajectory: the columns of `sim::column_names`, one value per sample.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Columns(pub Vec<Vec<f64>>);

impl Columns {
    pub fn samples(&self) -> usize {
        self.0.first().map_or(0, Vec::len)
    }

    /// Column after column, little-endian f64.
    pub fn encode(&self) -> Vec<u8> {
        Blob::of(&self.0).bytes
    }

    pub fn decode(columns: usize, samples: usize, bytes: &[u8]) -> Option<Columns> {
        if bytes.len() != columns * samples * 8 {
            return None;
        }
        if samples == 0 {
            return Some(Columns(vec![Vec::new(); columns]));
        }
        let column = |bytes: &[u8]| -> Vec<f64> {
            bytes
                .chunks_exact(8)
                .map(|value| f64::from_le_bytes(value.try_into().expect("8 bytes")))
                .collect()
        };
        Some(Columns(
            bytes.chunks_exact(samples * 8).map(column).collect(),
        ))
    }
}

/// Appends `values` to `out` as little-endian f64: one copy on a little-endian machine.
pub fn put_f64s(out: &mut Vec<u8>, values: &[f64]) {
    #[cfg(target_endian = "little")]
    {
        // SAFETY: f64 has no padding and every bit pattern is a valid u8; the slice covers
        // exactly the bytes of `values`, which outlive it; u8 needs no alignment.
        let bytes = unsafe {
            std::slice::from_raw_parts(values.as_ptr().cast::<u8>(), std::mem::size_of_val(values))
        };
        out.extend_from_slice(bytes);
    }
    #[cfg(not(target_endian = "little"))]
    for value in values {
        out.extend_from_slice(&value.to_le_bytes());
    }
}

/// A trajectory encoded as the store keeps it (the `trajectories.data` BLOB): `columns`
/// columns of `samples` samples, column after column, little-endian f64.
#[derive(Debug, Clone, PartialEq)]
pub struct Blob {
    pub columns: usize,
    pub samples: usize,
    /// The time of the last sample (column 0 is t).
    pub last_t: Option<f64>,
    pub bytes: Vec<u8>,
}

impl Blob {
    /// The blob of `columns`, of equal lengths.
    pub fn of<S: AsRef<[f64]>>(columns: &[S]) -> Blob {
        let samples = columns.first().map_or(0, |c| c.as_ref().len());
        let mut bytes = Vec::with_capacity(columns.len() * samples * 8);
        for column in columns {
            put_f64s(&mut bytes, column.as_ref());
        }
        Blob {
            columns: columns.len(),
            samples,
            last_t: columns.first().and_then(|t| t.as_ref().last().copied()),
            bytes,
        }
    }
}

/// How a job ended, as the store records it.
#[derive(Debug, Clone)]
pub struct Finish<'a> {
    pub status: JobStatus,
    pub finished_at: Option<i64>,
    pub summary: Option<&'a Summary>,
    pub statistics: Option<&'a Statistics>,
    pub convergence: Option<&'a Convergence>,
    pub design: Option<&'a Design>,
    pub error: Option<&'a str>,
    pub attempts: u32,
    pub samples: u64,
    pub last_t: Option<f64>,
    /// Stored when present; an interrupted job keeps none, since it will run again.
    pub trajectory: Option<&'a Blob>,
}

impl<'a> Finish<'a> {
    /// An end without a result (cancelled while queued, failed before it ran): `status`
    /// at `finished_at`, with `error`, after `attempts` runs.
    pub fn without_result(
        status: JobStatus,
        finished_at: Option<i64>,
        error: Option<&'a str>,
        attempts: u32,
    ) -> Finish<'a> {
        Finish {
            status,
            finished_at,
            summary: None,
            statistics: None,
            convergence: None,
            design: None,
            error,
            attempts,
            samples: 0,
            last_t: None,
            trajectory: None,
        }
    }

    /// A job failed now with `error`, without a result.
    pub fn failed(error: Option<&'a str>, attempts: u32) -> Finish<'a> {
        Finish::without_result(JobStatus::Failed, Some(super::now_ms()), error, attempts)
    }

    /// This end without its trajectory, with `error` (why it is not stored).
    pub fn without_trajectory(&self, error: &'a str) -> Finish<'a> {
        Finish {
            trajectory: None,
            samples: 0,
            last_t: None,
            error: Some(error),
            ..self.clone()
        }
    }
}

/// What one run produced.
pub(crate) struct RunResult {
    pub status: JobStatus,
    pub summary: Option<Summary>,
    pub statistics: Option<Statistics>,
    pub convergence: Option<Convergence>,
    pub design: Option<Design>,
    pub error: Option<String>,
    /// For a study run in chunks: how many items each replica ran.
    pub runners: Option<std::collections::BTreeMap<String, u64>>,
}

impl RunResult {
    /// A result with nothing in it, `failed`.
    pub(crate) fn empty() -> RunResult {
        RunResult {
            status: JobStatus::Failed,
            summary: None,
            statistics: None,
            convergence: None,
            design: None,
            error: None,
            runners: None,
        }
    }
}
