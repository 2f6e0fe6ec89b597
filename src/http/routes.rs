//! The handlers of SPEC 5.4, each documented for the OpenAPI description.

use std::collections::BTreeMap;

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::auth::JobId;
use super::error::{ApiError, ErrorBody, JsonBody, QueryParams};
use super::wire::*;
use super::AppState;
use crate::jobs::Columns;
use crate::sim::{self, presets::PRESETS};
use crate::study::{self, Bands};

/// The default and the largest page of `GET /api/jobs`.
const DEFAULT_PAGE: u32 = 50;
const MAX_PAGE: u32 = 1000;

/// Submit a job: a full spec or a preset with overrides. Answers at once with the queued job.
#[utoipa::path(post, path = "/api/jobs", tag = "jobs",
    request_body(content = JobRequest, description = "A full spec (SPEC 5.1) or {\"preset\", \"overrides\"}"),
    responses(
        (status = 202, description = "Accepted and queued", body = JobView),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 413, description = "Body over 256 KiB", body = ErrorBody),
        (status = 415, description = "No JSON content type", body = ErrorBody),
        (status = 422, description = "Invalid spec (`invalid_spec`) or over a limit (`limit_exceeded`), every problem with its field path", body = ErrorBody),
        (status = 429, description = "Past a quota of the caller's workspace (`quota_exceeded`, the limit named; SPEC 6.6); Retry-After for `max_queued`", body = ErrorBody),
        (status = 503, description = "Queue full or shutting down; see Retry-After", body = ErrorBody,
         headers(("Retry-After" = u64, description = "Seconds to wait before trying again"))),
    ))]
pub async fn submit(
    State(state): State<AppState>,
    caller: super::auth::Caller,
    JsonBody(body): JsonBody,
) -> Result<Response, ApiError> {
    if let (Some(member), Some(name)) = (caller.member(), body["preset"].as_str()) {
        let is_exercise = state.jobs.config().presets.get(name).is_some();
        if is_exercise && !member.offers(name) {
            return Err(ApiError::invalid(vec![sim::Problem::new(
                "preset",
                format!(
                    "the exercise `{name}` is not offered in workspace `{}`",
                    member.workspace_name
                ),
            )]));
        }
    }
    let record = state.jobs.submit(body, caller.member()).await?;
    let location = format!("/api/jobs/{}", record.id);
    Ok((
        StatusCode::ACCEPTED,
        [(header::LOCATION, location)],
        Json(super::lab::view(&state, record).await?),
    )
        .into_response())
}

/// Check a job body without running it.
#[utoipa::path(post, path = "/api/validate", tag = "jobs",
    request_body(content = JobRequest, description = "The same body as POST /api/jobs"),
    responses(
        (status = 200, description = "Valid: the resolved spec and its warnings", body = Validated),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 413, description = "Body over 256 KiB", body = ErrorBody),
        (status = 415, description = "No JSON content type", body = ErrorBody),
        (status = 422, description = "Invalid spec or over a limit", body = ErrorBody),
    ))]
pub async fn validate(
    State(state): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Json<Validated>, ApiError> {
    let (spec, _) = state.jobs.validate(body).await?;
    Ok(Json(Validated {
        spec: spec.input,
        warnings: spec.warnings,
    }))
}

/// List jobs, newest first, without their specs.
#[utoipa::path(get, path = "/api/jobs", tag = "jobs", params(ListQuery),
    responses(
        (status = 200, description = "A page of jobs and the total", body = JobList),
        (status = 400, description = "Malformed query parameters", body = ErrorBody),
    ))]
pub async fn list(
    State(state): State<AppState>,
    caller: super::auth::Caller,
    QueryParams(query): QueryParams<ListQuery>,
) -> Result<Json<JobList>, ApiError> {
    let limit = query.limit.unwrap_or(DEFAULT_PAGE).min(MAX_PAGE);
    let offset = query.offset.unwrap_or(0);
    let (jobs, total) = state.jobs.list(&caller.scope(), limit, offset).await?;
    Ok(Json(JobList {
        jobs: super::lab::views(&state, jobs).await?,
        total,
    }))
}

/// One job, with its spec.
#[utoipa::path(get, path = "/api/jobs/{id}", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id")),
    responses(
        (status = 200, description = "The job", body = JobView),
        (status = 404, description = "No such job", body = ErrorBody),
    ))]
pub async fn get(
    State(state): State<AppState>,
    JobId(id): JobId,
) -> Result<Json<JobView>, ApiError> {
    match state.jobs.get(id).await? {
        Some(record) => Ok(Json(super::lab::view(&state, record).await?)),
        None => Err(ApiError::job_not_found(id)),
    }
}

/// Cancel a queued or running job (within 100 ms); what was computed is kept. A job that
/// has ended already is answered unchanged. With `?purge=true`, delete the job instead
/// (SPEC 6.6): a queued or running one is cancelled first, then the job and its
/// trajectory go, and the answer is 204.
#[utoipa::path(delete, path = "/api/jobs/{id}", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id"), CancelQuery),
    responses(
        (status = 200, description = "The job as it ended (status `cancelled` unless it had ended before)", body = JobView),
        (status = 204, description = "With `purge=true`: the job and its trajectory are deleted"),
        (status = 400, description = "A malformed `purge`", body = ErrorBody),
        (status = 404, description = "No such job", body = ErrorBody),
    ))]
pub async fn cancel(
    State(state): State<AppState>,
    JobId(id): JobId,
    QueryParams(query): QueryParams<CancelQuery>,
) -> Result<Response, ApiError> {
    if query.purge.unwrap_or(false) {
        return if state.jobs.delete(id).await? {
            Ok(StatusCode::NO_CONTENT.into_response())
        } else {
            Err(ApiError::job_not_found(id))
        };
    }
    match state.jobs.cancel(id).await? {
        Some(record) => Ok(Json(super::lab::view(&state, record).await?).into_response()),
        None => Err(ApiError::job_not_found(id)),
    }
}

/// The trajectory: every sample computed so far, as JSON columns or CSV. For an ensemble
/// job, its bands (`statistics.bands`, once it ended) or, with `member`, the trajectory of
/// that member of one variant, run again alone on its own seed.
#[utoipa::path(get, path = "/api/jobs/{id}/trajectory", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id"), TrajectoryQuery),
    responses(
        (status = 200, description = "The columns of SPEC 5.2 (of one run, or of ensemble member \
            `member`); for an ensemble job without `member`, its bands: JSON \
            `statistics.bands` (an empty object until the job ends) or CSV (variant, t, members, \
            then mean/q05/q50/q95 of e, x1..xn, u)",
         content((Trajectory = "application/json"), (String = "text/csv"))),
        (status = 400, description = "Unknown format, a malformed `member`, or `variant` without `member`", body = ErrorBody),
        (status = 404, description = "No such job, or no such member or variant in it", body = ErrorBody),
        (status = 422, description = "The stored spec no longer passes validation (the service limits changed)", body = ErrorBody),
    ))]
pub async fn trajectory(
    State(state): State<AppState>,
    JobId(id): JobId,
    QueryParams(query): QueryParams<TrajectoryQuery>,
) -> Result<Response, ApiError> {
    let format = query.format.unwrap_or_default();
    if let Some(member) = query.member {
        let variant = query.variant.as_deref().unwrap_or("base");
        return member_trajectory(&state, id, variant, member, format).await;
    }
    if query.variant.is_some() {
        return Err(ApiError::bad_request(
            "`variant` names the variant of a `member`: give `member` too",
        ));
    }
    let Some(samples) = state.jobs.samples(id).await? else {
        return Err(ApiError::job_not_found(id));
    };
    let (ensemble, n) = match &samples {
        crate::jobs::Samples::Live(job) => (job.is_ensemble(), job.shape.n),
        crate::jobs::Samples::Mirror(mirror) => (mirror.is_ensemble(), mirror.order()),
        crate::jobs::Samples::Stored(_) => {
            let stored = samples.stored_record().expect("a stored job");
            let n = stored.spec.as_ref().map_or(1, |spec| spec.sim.x0.len());
            (stored.ensemble.is_some(), n)
        }
    };
    if ensemble {
        // The bands are read in place (not copied per request) and serialised off the runtime.
        return tokio::task::spawn_blocking(move || {
            // A live job has bands once it has ended, just before it leaves memory.
            let live = match &samples {
                crate::jobs::Samples::Live(job) => {
                    job.state().statistics.clone().and_then(|s| s.bands)
                }
                // A job running on another replica has bands once its mirror read its end.
                crate::jobs::Samples::Mirror(mirror) => {
                    mirror.record().statistics.and_then(|s| s.bands)
                }
                crate::jobs::Samples::Stored(_) => None,
            };
            let bands = live.as_ref().or_else(|| {
                samples
                    .stored_record()
                    .and_then(|record| record.statistics.as_ref())
                    .and_then(|statistics| statistics.bands.as_ref())
            });
            bands_response(id, bands, format)
        })
        .await
        .map_err(ApiError::internal);
    }
    let names = sim::column_names(n);
    Ok(streamed_columns(names, samples, format, &id.to_string()))
}

/// Values in one chunk of a streamed trajectory (about 100 KB of text).
const CHUNK_VALUES: usize = 8192;

/// A trajectory answered chunk by chunk from the job's samples (shared, never copied whole
/// per request): the body is produced as fast as the client reads it, so a client that
/// stops reading holds one chunk. The bytes are those of [`trajectory_json`] and
/// [`crate::csv::write_csv`]; a running job answers the samples it had when asked.
fn streamed_columns(
    names: Vec<String>,
    samples: crate::jobs::Samples,
    format: TrajectoryFormat,
    name: &str,
) -> Response {
    let len = samples.buffer().len();
    let width = samples.buffer().width().min(names.len());
    let chunks = Chunks {
        samples,
        names,
        format,
        len,
        width,
        column: 0,
        row: 0,
        started: false,
        done: false,
    };
    let stream = futures::stream::unfold(chunks, |mut chunks| async move {
        chunks
            .next_chunk()
            .map(|bytes| (Ok::<_, std::convert::Infallible>(bytes), chunks))
    });
    let body = axum::body::Body::from_stream(stream);
    match format {
        TrajectoryFormat::Json => {
            ([(header::CONTENT_TYPE, "application/json")], body).into_response()
        }
        TrajectoryFormat::Csv => {
            let mut response = csv_response(Vec::new(), name);
            *response.body_mut() = body;
            response
        }
    }
}

/// Where a streamed trajectory is.
struct Chunks {
    samples: crate::jobs::Samples,
    names: Vec<String>,
    format: TrajectoryFormat,
    /// Samples answered.
    len: usize,
    /// Columns answered.
    width: usize,
    /// The next column (JSON) ...
    column: usize,
    /// ... and the next sample.
    row: usize,
    started: bool,
    done: bool,
}

impl Chunks {
    fn next_chunk(&mut self) -> Option<axum::body::Bytes> {
        if self.done {
            return None;
        }
        let mut out = Vec::with_capacity(CHUNK_VALUES * 20);
        let buffer = self.samples.buffer();
        match self.format {
            TrajectoryFormat::Json => {
                if !self.started {
                    out.extend_from_slice(b"{\"names\":");
                    serde_json::to_writer(&mut out, &self.names).expect("write to a Vec");
                    out.extend_from_slice(b",\"columns\":{");
                    self.started = true;
                }
                if self.column == self.width {
                    out.extend_from_slice(b"}}");
                    self.done = true;
                    return Some(out.into());
                }
                if self.row == 0 {
                    if self.column > 0 {
                        out.push(b',');
                    }
                    serde_json::to_writer(&mut out, &self.names[self.column])
                        .expect("write to a Vec");
                    out.extend_from_slice(b":[");
                }
                let end = self.len.min(self.row + CHUNK_VALUES);
                let values = buffer.read_column(self.column, self.row, end);
                for (k, value) in values.iter().enumerate() {
                    if self.row + k > 0 {
                        out.push(b',');
                    }
                    serde_json::to_writer(&mut out, value).expect("write to a Vec");
                }
                self.row = end;
                if self.row == self.len {
                    out.push(b']');
                    self.column += 1;
                    self.row = 0;
                }
            }
            TrajectoryFormat::Csv => {
                if !self.started {
                    crate::csv::write_header(&mut out, &self.names[..self.width])
                        .expect("write to a Vec");
                    self.started = true;
                }
                let rows = (CHUNK_VALUES / self.width.max(1)).max(1);
                let end = self.len.min(self.row + rows);
                let columns = buffer.read(self.row, end);
                crate::csv::write_rows(&mut out, &columns[..self.width]).expect("write to a Vec");
                self.row = end;
                if self.row == self.len {
                    self.done = true;
                }
            }
        }
        Some(out.into())
    }
}

/// Member `member` of `variant` of an ensemble job, run again alone.
async fn member_trajectory(
    state: &AppState,
    id: uuid::Uuid,
    variant: &str,
    member: usize,
    format: TrajectoryFormat,
) -> Result<Response, ApiError> {
    // The member and variant are checked against the stored record before the spec is
    // compiled: a request for a member that does not exist costs no validation.
    let Some(record) = state.jobs.get(id).await? else {
        return Err(ApiError::job_not_found(id));
    };
    let Some(info) = record.ensemble else {
        return Err(ApiError::not_found(format!(
            "job `{id}` is a single run: it has no members (leave out `member`)"
        )));
    };
    if !info.variants.iter().any(|name| name == variant) {
        return Err(ApiError::not_found(format!(
            "job `{id}` has no variant `{variant}`: one of {}",
            info.variants.join(", ")
        )));
    }
    let no_member = || {
        ApiError::not_found(format!(
            "job `{id}` has no member {member}: its members are 0 to {}",
            info.runs.saturating_sub(1)
        ))
    };
    if member >= info.runs {
        return Err(no_member());
    }
    let Some(spec) = state.jobs.spec(id).await? else {
        return Err(ApiError::job_not_found(id));
    };
    let spec = spec.map_err(ApiError::invalid)?;
    let Some(alone) = study::member_spec(&spec, variant, member) else {
        return Err(no_member());
    };
    let names = sim::column_names(alone.n);
    let columns = state.jobs.run_member(alone).await.map_err(|e| {
        ApiError::internal(format!("re-running member {member} of `{variant}`: {e}"))
    })?;
    let name = format!("{id}-{variant}-{member}");
    tokio::task::spawn_blocking(move || columns_response(&names, &columns, format, &name))
        .await
        .map_err(ApiError::internal)
}

/// Trajectory columns as JSON or as a CSV attachment `backstep-{name}.csv`.
fn columns_response(
    names: &[String],
    columns: &Columns,
    format: TrajectoryFormat,
    name: &str,
) -> Response {
    match format {
        TrajectoryFormat::Json => (
            [(header::CONTENT_TYPE, "application/json")],
            trajectory_json(names, &columns.0),
        )
            .into_response(),
        TrajectoryFormat::Csv => {
            let mut out = Vec::new();
            crate::csv::write_csv(&mut out, names, &columns.0).expect("write to a Vec");
            csv_response(out, name)
        }
    }
}

/// The bands of an ensemble job as JSON (`statistics.bands`, `{}` before the end) or CSV.
fn bands_response(
    id: uuid::Uuid,
    bands: Option<&BTreeMap<String, Bands>>,
    format: TrajectoryFormat,
) -> Response {
    let empty = BTreeMap::new();
    let bands = bands.unwrap_or(&empty);
    match format {
        TrajectoryFormat::Json => (
            [(header::CONTENT_TYPE, "application/json")],
            serde_json::to_vec(bands).expect("JSON serialises"),
        )
            .into_response(),
        TrajectoryFormat::Csv => {
            let text = study::bands_csv(bands);
            csv_response(text.into_bytes(), &format!("{id}-bands"))
        }
    }
}

fn csv_response(body: Vec<u8>, name: &str) -> Response {
    // The name holds a variant name a user chose: keep a safe header value of it.
    let name: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let disposition = format!("attachment; filename=\"backstep-{name}.csv\"");
    (
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_string()),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        body,
    )
        .into_response()
}

/// The presets (SPEC 3), then the lab exercises of `--presets` (SPEC 6.6).
#[utoipa::path(get, path = "/api/presets", tag = "presets",
    responses((status = 200, description = "Every preset", body = PresetList)))]
pub async fn presets(
    State(state): State<AppState>,
    caller: super::auth::Caller,
) -> Json<PresetList> {
    // A member sees the exercises its workspace offers; the paper's presets are everyone's.
    let member = caller.member();
    let mut presets: Vec<PresetInfo> = PRESETS
        .iter()
        .map(|preset| PresetInfo {
            name: preset.name.to_string(),
            description: preset.description.to_string(),
            exercise: None,
        })
        .collect();
    presets.extend(
        state
            .jobs
            .config()
            .presets
            .iter()
            .filter(|lab| member.is_none_or(|m| m.offers(&lab.name)))
            .map(|lab| PresetInfo {
                name: lab.name.clone(),
                description: lab.title.clone(),
                exercise: Some(Exercise::from(lab)),
            }),
    );
    Json(PresetList { presets })
}

/// One preset with its full spec.
#[utoipa::path(get, path = "/api/presets/{name}", tag = "presets",
    params(("name" = String, Path, description = "Preset name")),
    responses(
        (status = 200, description = "The preset", body = PresetDetail),
        (status = 404, description = "No such preset", body = ErrorBody),
    ))]
pub async fn preset(
    State(state): State<AppState>,
    caller: super::auth::Caller,
    axum::extract::Path(name): axum::extract::Path<String>,
) -> Result<Json<PresetDetail>, ApiError> {
    let labs = &state.jobs.config().presets;
    if caller.member().is_some_and(|m| !m.offers(&name)) && labs.get(&name).is_some() {
        return Err(ApiError::not_found(format!(
            "no preset `{name}` in this workspace"
        )));
    }
    let unknown = || {
        let mut names = sim::presets::preset_names();
        for lab in labs.iter() {
            names.push_str(", ");
            names.push_str(&lab.name);
        }
        ApiError::not_found(format!("no preset `{name}`: one of {names}"))
    };
    let (description, document, exercise) = match PRESETS.iter().find(|p| p.name == name) {
        Some(info) => (
            info.description.to_string(),
            sim::presets::preset(&name).ok_or_else(unknown)?,
            None,
        ),
        None => {
            let lab = labs.get(&name).ok_or_else(unknown)?;
            (
                lab.title.clone(),
                lab.document.clone(),
                Some(Exercise::from(lab)),
            )
        }
    };
    let spec = sim::parse_document(&document)
        .map_err(|_| ApiError::internal(format!("preset `{name}` does not parse")))?;
    Ok(Json(PresetDetail {
        name,
        description,
        spec,
        exercise,
    }))
}

/// Liveness and load.
#[utoipa::path(get, path = "/api/health", tag = "operations",
    responses((status = 200, description = "The service is up", body = Health)))]
pub async fn health(State(state): State<AppState>) -> Json<Health> {
    let jobs = &state.jobs;
    Json(Health {
        status: if jobs.is_accepting() {
            "ok"
        } else {
            "shutting_down"
        }
        .to_string(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        workers: jobs.config().workers,
        running: jobs.running(),
        queue_depth: jobs.queue_depth(),
        queue_capacity: jobs.config().queue_capacity,
    })
}

/// Prometheus metrics: jobs by status, queue depth, run durations, simulated steps.
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses((status = 200, description = "Prometheus text exposition format 0.0.4",
               content_type = "text/plain; version=0.0.4", body = String)))]
pub async fn metrics(
    _: super::auth::AdminOnly,
    State(state): State<AppState>,
) -> Result<Response, ApiError> {
    let text = state.jobs.metrics_text().await?;
    Ok((
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        text,
    )
        .into_response())
}

/// Unknown API paths.
pub async fn not_found(uri: axum::http::Uri) -> ApiError {
    ApiError::not_found(format!("no route `{}`", uri.path()))
}

/// Known paths with another method.
pub async fn method_not_allowed(method: axum::http::Method, uri: axum::http::Uri) -> ApiError {
    ApiError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        format!("`{method}` is not allowed on `{}`", uri.path()),
    )
}
