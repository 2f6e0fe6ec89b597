//! The JSON shapes of the API and the websocket (docs/wire.md), with their schemas.

use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize, Serializer};
use serde_json::Value;
use utoipa::{IntoParams, ToSchema};
use uuid::Uuid;

use crate::jobs::{EnsembleInfo, JobRecord, JobStatus};
use crate::sim::{SpecInput, Summary, Warning};
use crate::study::convergence::Convergence;
use crate::study::sweep::SweepResult;
use crate::study::tune::{Best, Evaluation, TuneResult};
use crate::study::Statistics;

/// A job: its spec, state, progress and, once it ended, its summary.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct JobView {
    pub id: Uuid,
    pub status: JobStatus,
    /// The preset the job started from, if any.
    pub preset: Option<String>,
    /// For an ensemble or comparison (SPEC 5.5), its members per variant and its variant
    /// names, from submission on; null for a single run.
    pub ensemble: Option<EnsembleInfo>,
    /// RFC 3339, UTC, milliseconds.
    pub created_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
    /// The full resolved spec (presets and overrides applied); absent in listings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spec: Option<SpecInput>,
    /// Warnings of the feasibility checks (SPEC 2.7).
    pub warnings: Vec<Warning>,
    pub progress: Progress,
    /// The metrics of SPEC 2.6 once the run ended.
    pub summary: Option<Summary>,
    /// Ensemble statistics (SPEC 5.5); null for single runs. Listings leave out `bands`.
    pub statistics: Option<Statistics>,
    /// The result of a convergence study (SPEC 6.3), once it ended; absent for other jobs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub convergence: Option<Convergence>,
    /// The points of a sweep (SPEC 6.5), those finished so far while it runs; absent for
    /// other jobs and in listings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepResult>,
    /// The evaluations of a tuning run (SPEC 6.5), so far while it runs, with the best and
    /// its validation once it ended; absent for other jobs and in listings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tune: Option<TuneResult>,
    /// Why a `failed` job failed.
    pub error: Option<String>,
    /// Who submitted it, with `--auth` (SPEC 6.6); absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub owner: Option<crate::jobs::owners::Owner>,
    /// Runs started: a run cut short by a crash (of the server, or of the replica that ran
    /// it) counts; a job found running after two is `failed` (SPEC 5.4, 6.7).
    pub attempts: u32,
    /// The replica that ran the job, or runs it: `host:pid` (SPEC 6.7); absent until a
    /// run started.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runner: Option<String>,
    /// For a finished ensemble, comparison, sweep or convergence study: how many of its
    /// items (members of every variant, (point, member) pairs, (member, level) runs) each
    /// replica ran, by `host:pid` (SPEC 6.7); absent for other jobs.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub runners: Option<std::collections::BTreeMap<String, u64>>,
    /// For a job of a lab exercise with a goal (SPEC 6.6), once it ended: whether it
    /// passed, each check with the job's value, or `graded: false` and the reason.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal: Option<crate::lab::Grade>,
    /// What the job changed against `changes_against` (its preset, or for a full spec the
    /// built-in preset it is closest to): `[{"path", "from", "to"}]`; absent when it is
    /// close to none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub changes: Option<Vec<crate::lab::Change>>,
    /// The preset `changes` are counted against.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub changes_against: Option<String>,
}

/// How far a job got.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Progress {
    /// Time [s] of the last computed sample.
    pub t: f64,
    pub t_end: f64,
    /// Samples computed so far.
    pub samples: u64,
    /// Ensemble members done (ensemble jobs only; a member is done once every variant ran
    /// it): updated while the job runs; at the end, the members the statistics cover.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runs_done: Option<usize>,
    /// Ensemble members asked for (ensemble jobs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runs: Option<usize>,
}

impl From<JobRecord> for JobView {
    fn from(record: JobRecord) -> JobView {
        JobView {
            id: record.id,
            status: record.status,
            preset: record.preset,
            ensemble: record.ensemble,
            created_at: rfc3339(record.created_at),
            started_at: record.started_at.map(rfc3339),
            finished_at: record.finished_at.map(rfc3339),
            spec: record.spec.map(|spec| (*spec).clone()),
            warnings: record.warnings,
            progress: Progress {
                t: record.last_t.unwrap_or(0.0),
                t_end: record.t_end,
                samples: record.samples,
                runs_done: record.runs.map(|(done, _)| done),
                runs: record.runs.map(|(_, runs)| runs),
            },
            summary: record.summary,
            statistics: record.statistics,
            convergence: record.convergence,
            sweep: record.design.as_ref().and_then(|d| d.sweep().cloned()),
            tune: record.design.as_ref().and_then(|d| d.tune().cloned()),
            error: record.error,
            owner: record.owner,
            attempts: record.attempts,
            runner: record.runner,
            runners: record.runners,
            goal: None,
            changes: None,
            changes_against: None,
        }
    }
}

/// A page of jobs, newest first.
#[derive(Debug, Serialize, ToSchema)]
pub struct JobList {
    /// The jobs, without their specs.
    pub jobs: Vec<JobView>,
    /// Jobs in the database.
    pub total: u64,
}

/// Paging of `GET /api/jobs`.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct ListQuery {
    /// At most this many jobs (default 50, at most 1000).
    pub limit: Option<u32>,
    /// Skip this many of the newest jobs first (default 0).
    pub offset: Option<u32>,
}

/// Options of `DELETE /api/jobs/{id}`.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct CancelQuery {
    /// `true`: delete the job and its trajectory (after cancelling it if it has not
    /// ended); default `false`: cancel only.
    pub purge: Option<bool>,
}

/// The format of a trajectory.
#[derive(Debug, Clone, Copy, Default, Deserialize, ToSchema, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum TrajectoryFormat {
    #[default]
    Json,
    Csv,
}

/// Options of `GET /api/jobs/{id}/trajectory`.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct TrajectoryQuery {
    /// `json` (default) or `csv`.
    pub format: Option<TrajectoryFormat>,
    /// Ensemble jobs: the 0-based member whose trajectory to answer. The member is run
    /// again alone, on its own seed, so it is the same as inside the ensemble. Without it,
    /// an ensemble job answers its bands.
    pub member: Option<usize>,
    /// With `member`: the variant, `base` (default) or a `compare` name.
    pub variant: Option<String>,
}

/// How a stream sends its samples.
#[derive(Debug, Clone, Copy, Default, Deserialize, ToSchema, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum StreamFormat {
    /// `samples` text frames of JSON.
    #[default]
    Json,
    /// Binary frames of little-endian f64 columns (`samples_binary`, docs/wire.md); the
    /// other frames stay JSON text.
    Binary,
}

/// Options of `GET /api/jobs/{id}/stream`.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct StreamQuery {
    /// `json` (default) or `binary`: how the samples travel.
    pub format: Option<StreamFormat>,
    /// The index of the first sample to send (default 0). A client that has samples
    /// 0..from-1 and reconnects resumes here instead of receiving them again.
    pub from: Option<usize>,
}

/// The first four bytes of a binary samples frame.
pub const BINARY_MAGIC: [u8; 4] = *b"BSS1";

/// A binary samples frame: the 4 bytes `BSS1`, then three little-endian u32: `start` (the
/// index of the first sample), `count` (samples per column) and the number of columns (in
/// the order of the hello frame's names), then the columns one after the other, `count`
/// little-endian f64 each (non-finite values as they are). The 16-byte header keeps the
/// values 8-byte aligned, so a browser reads them as one `Float64Array` without copying.
pub fn samples_binary<S: AsRef<[f64]>>(start: usize, columns: &[S]) -> Vec<u8> {
    let count = columns.first().map_or(0, |c| c.as_ref().len());
    let word = |n: usize| u32::try_from(n).unwrap_or(u32::MAX).to_le_bytes();
    let mut out = Vec::with_capacity(16 + 8 * count * columns.len());
    out.extend_from_slice(&BINARY_MAGIC);
    out.extend_from_slice(&word(start));
    out.extend_from_slice(&word(count));
    out.extend_from_slice(&word(columns.len()));
    for column in columns {
        crate::jobs::model::put_f64s(&mut out, column.as_ref());
    }
    out
}

/// A trajectory as named columns, one value per recorded sample.
#[derive(Debug, Serialize, ToSchema)]
pub struct Trajectory {
    /// Column names in order: t, yd, x1..xn, z1..zn, alpha1..alpha{n-1}, theta1..thetan, v, rho, u.
    pub names: Vec<String>,
    /// One array per name.
    #[schema(value_type = Object)]
    pub columns: Value,
}

/// A job body: a full spec, or a preset with a merge patch (documentation only; the
/// handlers read the body as JSON and resolve it with `sim::prepare`).
#[allow(dead_code)]
#[derive(Debug, Deserialize, ToSchema)]
#[serde(untagged)]
pub enum JobRequest {
    Preset(PresetJob),
    Spec(Box<SpecInput>),
}

/// A preset with overrides.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PresetJob {
    /// A preset name (see `GET /api/presets`).
    pub preset: String,
    /// A JSON merge patch (RFC 7386) applied to the preset's spec.
    #[schema(value_type = Option<Object>)]
    pub overrides: Option<Value>,
}

/// The answer of `POST /api/validate`.
#[derive(Debug, Serialize, ToSchema)]
pub struct Validated {
    /// The full resolved spec.
    pub spec: SpecInput,
    pub warnings: Vec<Warning>,
}

/// A preset in the list.
#[derive(Debug, Serialize, ToSchema)]
pub struct PresetInfo {
    pub name: String,
    pub description: String,
    /// A lab exercise's (`--presets`, SPEC 6.6): its title, its task text and the spec
    /// paths a job of it may not change; absent for the built-in presets.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exercise: Option<Exercise>,
}

/// What a lab exercise (`--presets DIR`) asks of a student.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Exercise {
    pub title: String,
    /// Plain text, shown on the dashboard.
    pub task: String,
    /// What a job must reach to pass, graded by the server; absent without one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal: Option<crate::lab::Goal>,
    /// Spec paths (`controller.kb`, `controller.kb[0]`) that a job of this preset must
    /// leave as they are; a change answers 422 naming the path.
    pub locked: Vec<String>,
}

impl From<&crate::presets::LabPreset> for Exercise {
    fn from(preset: &crate::presets::LabPreset) -> Exercise {
        Exercise {
            title: preset.title.clone(),
            task: preset.task.clone(),
            goal: preset.goal.clone(),
            locked: preset.locked.clone(),
        }
    }
}

/// `GET /api/presets`.
#[derive(Debug, Serialize, ToSchema)]
pub struct PresetList {
    pub presets: Vec<PresetInfo>,
}

/// `GET /api/presets/{name}`.
#[derive(Debug, Serialize, ToSchema)]
pub struct PresetDetail {
    pub name: String,
    pub description: String,
    pub spec: SpecInput,
    /// A lab exercise's title, task and locked paths; absent for the built-in presets.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exercise: Option<Exercise>,
}

/// `GET /api/health`.
#[derive(Debug, Serialize, ToSchema)]
pub struct Health {
    /// `ok`, or `shutting_down`.
    pub status: String,
    pub version: String,
    pub workers: usize,
    pub running: usize,
    pub queue_depth: usize,
    pub queue_capacity: usize,
}

/// A text frame of the websocket of `GET /api/jobs/{id}/stream`, tagged by `type`: one
/// `hello` first, then `samples` (and `ensemble_progress` for ensemble jobs) in order, and
/// one `final` last, after which the server closes the socket.
// A frame borrows what it shows: it is built to be written at once.
#[derive(Debug, Serialize, ToSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Frame<'a> {
    /// Once, first: the job, and the names of the columns of the samples.
    Hello {
        job: &'a JobView,
        names: &'a [String],
    },
    /// Samples `start`, `start + 1`, ... in column batches, in order, with no gap and no
    /// repeat.
    Samples {
        /// The index of the first sample of the batch.
        start: usize,
        /// One array per column name, in the order of the names, all of the same length;
        /// non-finite values are null.
        #[schema(value_type = Object)]
        columns: NamedColumns<'a>,
    },
    /// Ensemble jobs: how many members are done, and the statistics so far (without bands).
    /// Convergence studies: how many runs (members times levels) are done, without
    /// statistics.
    EnsembleProgress {
        /// Members (of a convergence study: member runs) done.
        done: usize,
        /// Members (of a convergence study: members times levels) asked for.
        runs: usize,
        /// The statistics over the members done.
        statistics: Option<&'a Statistics>,
    },
    /// Tuning studies, after each evaluation (after its `ensemble_progress`): the
    /// evaluations numbered `from`, `from + 1`, ... not sent before on this socket (a late
    /// joiner gets them all, from 0) and the best so far.
    TuneProgress {
        /// The number of the first evaluation of the frame.
        from: usize,
        /// The evaluations `from`, `from + 1`, ..., as in the final `tune.evaluations`.
        evaluations: &'a [Evaluation],
        /// The best candidate so far by the rule of the final `tune.best`; null before the
        /// first that ran.
        best: Option<&'a Best>,
        /// Evaluations allowed.
        budget: usize,
    },
    /// Once, last: how the job ended.
    Final {
        status: JobStatus,
        /// The metrics of SPEC 2.6 of a single run; null for ensembles.
        summary: Option<&'a Summary>,
        /// Why a `failed` job failed.
        error: Option<&'a str>,
        /// Ensemble statistics; null for single runs.
        statistics: Option<&'a Statistics>,
        /// The result of a convergence study; absent for other jobs.
        #[serde(skip_serializing_if = "Option::is_none")]
        convergence: Option<&'a Convergence>,
        /// The result of a sweep; absent for other jobs.
        #[serde(skip_serializing_if = "Option::is_none")]
        sweep: Option<&'a SweepResult>,
        /// The result of a tuning run; absent for other jobs.
        #[serde(skip_serializing_if = "Option::is_none")]
        tune: Option<&'a TuneResult>,
        /// For a job of a lab exercise with a goal: how it meets it (as in the job).
        #[serde(skip_serializing_if = "Option::is_none")]
        goal: Option<&'a crate::lab::Grade>,
    },
}

impl Frame<'_> {
    /// The frame's JSON text.
    pub fn to_json(&self) -> String {
        let capacity = match self {
            Frame::Samples { columns, .. } => 64 + columns.samples() * columns.columns.len() * 20,
            _ => 1024,
        };
        let mut out = Vec::with_capacity(capacity);
        serde_json::to_writer(&mut out, self).expect("frames serialise");
        String::from_utf8(out).expect("JSON is UTF-8")
    }
}

/// Columns with their names, serialised as `{"name": [values...], ...}` in column order
/// (non-finite values as null) without copying them.
#[derive(Debug, Clone, Copy)]
pub struct NamedColumns<'a> {
    pub names: &'a [String],
    pub columns: &'a [Vec<f64>],
}

impl NamedColumns<'_> {
    /// Samples per column.
    pub fn samples(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }
}

impl Serialize for NamedColumns<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.columns.len()))?;
        for (name, column) in self.names.iter().zip(self.columns) {
            map.serialize_entry(name, column)?;
        }
        map.end()
    }
}

/// A `samples` frame.
pub fn samples_frame(start: usize, names: &[String], columns: &[Vec<f64>]) -> String {
    Frame::Samples {
        start,
        columns: NamedColumns { names, columns },
    }
    .to_json()
}

/// A trajectory body `{"names": [...], "columns": {...}}`.
pub fn trajectory_json(names: &[String], columns: &[Vec<f64>]) -> Vec<u8> {
    #[derive(Serialize)]
    struct Body<'a> {
        names: &'a [String],
        columns: NamedColumns<'a>,
    }
    let columns = NamedColumns { names, columns };
    let mut out = Vec::with_capacity(64 + columns.samples() * columns.columns.len() * 20);
    serde_json::to_writer(&mut out, &Body { names, columns }).expect("write to a Vec");
    out
}

/// Milliseconds since the Unix epoch as RFC 3339 in UTC with milliseconds.
pub fn rfc3339(ms: i64) -> String {
    let seconds = ms.div_euclid(1000);
    let millis = ms.rem_euclid(1000);
    let days = seconds.div_euclid(86_400);
    let second_of_day = seconds.rem_euclid(86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let day_of_era = z - era * 146_097;
    let year_of_era =
        (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let mp = (5 * day_of_year + 2) / 153;
    let day = day_of_year - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = year_of_era + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{millis:03}Z",
        second_of_day / 3600,
        second_of_day / 60 % 60,
        second_of_day % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_matches_known_dates() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00.000Z");
        // 2000-02-29 is a leap day of a century divisible by 400.
        assert_eq!(rfc3339(951_782_400_000), "2000-02-29T00:00:00.000Z");
        assert_eq!(rfc3339(1_797_058_800_123), "2026-12-12T07:00:00.123Z");
        assert_eq!(rfc3339(-1), "1969-12-31T23:59:59.999Z");
    }

    #[test]
    fn binary_frames_hold_a_header_and_the_columns_in_order() {
        let bytes = samples_binary(1000, &[vec![0.5, 1.0], vec![f64::NAN, -2.0]]);
        assert_eq!(bytes.len(), 16 + 4 * 8);
        assert_eq!(&bytes[..4], b"BSS1");
        let word = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap());
        assert_eq!((word(4), word(8), word(12)), (1000, 2, 2));
        let value =
            |k: usize| f64::from_le_bytes(bytes[16 + 8 * k..24 + 8 * k].try_into().unwrap());
        assert_eq!((value(0), value(1), value(3)), (0.5, 1.0, -2.0));
        assert!(value(2).is_nan());
    }

    #[test]
    fn columns_keep_their_order_and_null_non_finite_values() {
        let names = vec!["t".to_string(), "a".to_string()];
        let text = samples_frame(3, &names, &[vec![0.5, 1.0], vec![f64::NAN, -2.0]]);
        assert_eq!(
            text,
            r#"{"type":"samples","start":3,"columns":{"t":[0.5,1.0],"a":[null,-2.0]}}"#
        );
    }
}
