//! The handlers of SPEC 5.4, each documented for the OpenAPI description.

use std::collections::BTreeMap;

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::error::{ApiError, ErrorBody, JobId, JsonBody, QueryParams};
use super::wire::*;
use super::AppState;
use crate::jobs::{Columns, EnsembleInfo};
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
        (status = 503, description = "Queue full or shutting down; see Retry-After", body = ErrorBody,
         headers(("Retry-After" = u64, description = "Seconds to wait before trying again"))),
    ))]
pub async fn submit(
    State(state): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Response, ApiError> {
    let record = state.jobs.submit(body).await?;
    let location = format!("/api/jobs/{}", record.id);
    Ok((
        StatusCode::ACCEPTED,
        [(header::LOCATION, location)],
        Json(JobView::from(record)),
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
    QueryParams(query): QueryParams<ListQuery>,
) -> Result<Json<JobList>, ApiError> {
    let limit = query.limit.unwrap_or(DEFAULT_PAGE).min(MAX_PAGE);
    let offset = query.offset.unwrap_or(0);
    let (jobs, total) = state.jobs.list(limit, offset).await?;
    Ok(Json(JobList {
        jobs: jobs.into_iter().map(JobView::from).collect(),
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
        Some(record) => Ok(Json(JobView::from(record))),
        None => Err(ApiError::job_not_found(id)),
    }
}

/// Cancel a queued or running job (within 100 ms); what was computed is kept. A job that
/// has ended already is answered unchanged.
#[utoipa::path(delete, path = "/api/jobs/{id}", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id")),
    responses(
        (status = 200, description = "The job as it ended (status `cancelled` unless it had ended before)", body = JobView),
        (status = 404, description = "No such job", body = ErrorBody),
    ))]
pub async fn cancel(
    State(state): State<AppState>,
    JobId(id): JobId,
) -> Result<Json<JobView>, ApiError> {
    match state.jobs.cancel(id).await? {
        Some(record) => Ok(Json(JobView::from(record))),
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
    let Some((record, columns)) = state.jobs.trajectory(id).await? else {
        return Err(ApiError::job_not_found(id));
    };
    if record.ensemble.is_some() {
        let bands = record.statistics.and_then(|statistics| statistics.bands);
        return tokio::task::spawn_blocking(move || bands_response(id, bands.as_ref(), format))
            .await
            .map_err(ApiError::internal);
    }
    let n = record.spec.as_ref().map_or(1, |spec| spec.sim.x0.len());
    let names = sim::column_names(n);
    // Serialising a long trajectory takes a while: keep it off the runtime's threads.
    tokio::task::spawn_blocking(move || columns_response(&names, &columns, format, &id.to_string()))
        .await
        .map_err(ApiError::internal)
}

/// Member `member` of `variant` of an ensemble job, run again alone.
async fn member_trajectory(
    state: &AppState,
    id: uuid::Uuid,
    variant: &str,
    member: usize,
    format: TrajectoryFormat,
) -> Result<Response, ApiError> {
    let Some(spec) = state.jobs.spec(id).await? else {
        return Err(ApiError::job_not_found(id));
    };
    let spec = spec.map_err(ApiError::invalid)?;
    let Some(info) = EnsembleInfo::of(&spec) else {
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
    let Some(alone) = study::member_spec(&spec, variant, member) else {
        return Err(ApiError::not_found(format!(
            "job `{id}` has no member {member}: its members are 0 to {}",
            info.runs - 1
        )));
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

/// The presets (SPEC 3).
#[utoipa::path(get, path = "/api/presets", tag = "presets",
    responses((status = 200, description = "Every preset", body = PresetList)))]
pub async fn presets() -> Json<PresetList> {
    Json(PresetList {
        presets: PRESETS
            .iter()
            .map(|preset| PresetInfo {
                name: preset.name.to_string(),
                description: preset.description.to_string(),
            })
            .collect(),
    })
}

/// One preset with its full spec.
#[utoipa::path(get, path = "/api/presets/{name}", tag = "presets",
    params(("name" = String, Path, description = "Preset name")),
    responses(
        (status = 200, description = "The preset", body = PresetDetail),
        (status = 404, description = "No such preset", body = ErrorBody),
    ))]
pub async fn preset(
    axum::extract::Path(name): axum::extract::Path<String>,
) -> Result<Json<PresetDetail>, ApiError> {
    let unknown = || {
        ApiError::not_found(format!(
            "no preset `{name}`: one of {}",
            sim::presets::preset_names()
        ))
    };
    let info = PRESETS
        .iter()
        .find(|p| p.name == name)
        .ok_or_else(unknown)?;
    let document = sim::presets::preset(&name).ok_or_else(unknown)?;
    let spec = sim::parse_document(&document)
        .map_err(|_| ApiError::internal(format!("preset `{name}` does not parse")))?;
    Ok(Json(PresetDetail {
        name: info.name.to_string(),
        description: info.description.to_string(),
        spec,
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
pub async fn metrics(State(state): State<AppState>) -> Result<Response, ApiError> {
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
