//! Housekeeping at the HTTP edge (SPEC 6.6): retention (`POST /api/admin/gc`) and exports
//! of the caller's history: one CSV of summaries, and a zip of every job's spec, summary
//! and trajectory. Deleting one job is `DELETE /api/jobs/{id}?purge=true` (routes.rs).

use std::io::{Seek, Write};

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use utoipa::ToSchema;

use super::auth::Caller;
use super::error::{ApiError, ErrorBody, JsonBody};
use super::wire::JobView;
use super::AppState;
use crate::jobs::housekeeping::{parse_duration, GcReport};
use crate::jobs::owners::Scope;
use crate::sim::validate::deserialisation_problem;

/// What `POST /api/admin/gc` deletes.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GcRequest {
    /// Jobs that ended longer ago than this go, each with its trajectory: a whole number
    /// and a unit, `s`, `m`, `h`, `d` or `w` (`30d`, `12h`, `90m`).
    pub older_than: String,
}

fn invalid(path: &str, reason: String) -> ApiError {
    let mut error = ApiError::new(
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_request",
        format!("{path}: {reason}"),
    );
    error
        .details
        .push(deserialisation_problem(path, reason).into());
    error
}

/// Delete every job that ended longer ago than `older_than` (never a queued or running
/// one), then compact the database. The admin's (with `--auth`).
#[utoipa::path(post, path = "/api/admin/gc", tag = "operations",
    request_body = GcRequest,
    responses(
        (status = 200, description = "What was deleted, and the database's size before and after", body = GcReport),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 403, description = "With --auth: not the admin token", body = ErrorBody),
        (status = 413, description = "Body over 256 KiB", body = ErrorBody),
        (status = 415, description = "No JSON content type", body = ErrorBody),
        (status = 422, description = "`older_than` does not parse, with the reason", body = ErrorBody),
    ))]
pub async fn gc(
    _: super::auth::AdminOnly,
    State(state): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Json<GcReport>, ApiError> {
    let request: GcRequest = serde_path_to_error::deserialize(&body).map_err(|e| {
        let path = e.path().to_string();
        let reason = e.into_inner().to_string();
        let path = if path == "." {
            if reason.contains("older_than") {
                "older_than".to_string()
            } else {
                "(body)".to_string()
            }
        } else {
            path
        };
        invalid(&path, reason)
    })?;
    let older_than =
        parse_duration(&request.older_than).map_err(|reason| invalid("older_than", reason))?;
    Ok(Json(state.jobs.gc(older_than).await?))
}

/// Jobs read at once by an export.
const EXPORT_PAGE: u32 = 200;

/// The header of the summaries CSV.
const SUMMARY_COLUMNS: &[&str] = &[
    "id",
    "status",
    "preset",
    "workspace",
    "member",
    "created_at",
    "started_at",
    "finished_at",
    "t_end",
    "samples",
    "ensemble_runs",
    "variants",
    "output_index",
    "control_effort_index",
    "ise",
    "iae",
    "settling_time",
    "settled",
    "max_blf",
    "max_abs_z",
    "min_barrier_margin",
    "steps",
    "wall_ms",
    "error",
];

/// One line of the summaries CSV: text fields escaped by [`crate::csv::field`] (quoted,
/// spreadsheet formulas neutralised), numbers in their shortest round-trip form, vectors
/// as `a;b`.
fn summary_line(job: &JobView) -> String {
    use crate::csv::{field, format_number};
    let text = |value: Option<&str>| value.map_or_else(String::new, |v| field(v).into_owned());
    let number = |value: Option<f64>| value.map_or_else(String::new, format_number);
    let vector = |values: Option<&Vec<f64>>| {
        values.map_or_else(String::new, |values| {
            values
                .iter()
                .map(|&v| format_number(v))
                .collect::<Vec<_>>()
                .join(";")
        })
    };
    let summary = job.summary.as_ref();
    let fields = [
        job.id.to_string(),
        job.status.as_str().to_string(),
        text(job.preset.as_deref()),
        text(job.owner.as_ref().map(|o| o.workspace.as_str())),
        text(job.owner.as_ref().map(|o| o.member.as_str())),
        job.created_at.clone(),
        job.started_at.clone().unwrap_or_default(),
        job.finished_at.clone().unwrap_or_default(),
        format_number(job.progress.t_end),
        job.progress.samples.to_string(),
        job.ensemble
            .as_ref()
            .map_or_else(String::new, |e| e.runs.to_string()),
        job.ensemble
            .as_ref()
            .map_or_else(String::new, |e| field(&e.variants.join(";")).into_owned()),
        number(summary.map(|s| s.output_index)),
        number(summary.map(|s| s.control_effort_index)),
        number(summary.map(|s| s.ise)),
        number(summary.map(|s| s.iae)),
        number(summary.and_then(|s| s.settling_time)),
        summary.map_or_else(String::new, |s| s.settled.to_string()),
        number(summary.map(|s| s.max_blf)),
        vector(summary.map(|s| &s.max_abs_z)),
        vector(summary.map(|s| &s.min_barrier_margin)),
        summary.map_or_else(String::new, |s| s.steps.to_string()),
        number(summary.map(|s| s.wall_ms)),
        text(job.error.as_deref()),
    ];
    let mut line = fields.join(",");
    line.push('\n');
    line
}

fn summaries_header() -> String {
    format!("{}\n", SUMMARY_COLUMNS.join(","))
}

/// The history as one CSV of summaries.
#[utoipa::path(get, path = "/api/export/summaries.csv", tag = "jobs",
    responses(
        (status = 200, description = "Every job the caller sees, newest first, one line each: id, \
            status, preset, owner, times, and the summary's metrics (SPEC 2.6); text fields \
            quoted and spreadsheet formulas neutralised", content_type = "text/csv", body = String),
        (status = 401, description = "With --auth: no token, or an unknown or expired one", body = ErrorBody),
    ))]
pub async fn summaries(State(state): State<AppState>, caller: Caller) -> Response {
    let scope = caller.scope();
    // Page after page, as the client reads: one page of jobs is held at a time.
    // Paged by insertion order, not offset: a job submitted or deleted meanwhile does
    // not shift the pages, so each job is one line.
    let pages = futures::stream::unfold(
        (state, scope, None::<i64>, true, false),
        |(state, scope, before, first, done)| async move {
            if done {
                return None;
            }
            match state.jobs.page(&scope, EXPORT_PAGE, before).await {
                Ok((jobs, next)) => {
                    let mut out = if first {
                        summaries_header()
                    } else {
                        String::new()
                    };
                    for job in jobs {
                        out.push_str(&summary_line(&JobView::from(job)));
                    }
                    let done = next.is_none();
                    Some((
                        Ok::<_, std::io::Error>(out),
                        (state, scope, next, false, done),
                    ))
                }
                Err(error) => {
                    tracing::error!(%error, "reading the jobs for an export");
                    Some((
                        Err(std::io::Error::other(error)),
                        (state, scope, before, false, true),
                    ))
                }
            }
        },
    );
    (
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8"),
            (
                header::CONTENT_DISPOSITION,
                "attachment; filename=\"backstep-summaries.csv\"",
            ),
        ],
        axum::body::Body::from_stream(pages),
    )
        .into_response()
}

/// Every job the caller sees as a zip: `summaries.csv`, and per job (in a folder per
/// member with `--auth`) `job.json` (spec, summary, statistics), and `trajectory.csv` for a
/// single run, `bands.csv` for an ensemble. Built on a blocking thread into a temporary
/// file in the data folder, one export at a time, within `--max-export-bytes`.
#[utoipa::path(get, path = "/api/export/jobs.zip", tag = "jobs",
    responses(
        (status = 200, description = "The zip archive", content_type = "application/zip", body = String),
        (status = 401, description = "With --auth: no token, or an unknown or expired one", body = ErrorBody),
        (status = 422, description = "The jobs hold more than --max-export-bytes (`export_too_large`)", body = ErrorBody),
        (status = 503, description = "Another export is being built (`busy`); see Retry-After", body = ErrorBody),
    ))]
pub async fn archive(State(state): State<AppState>, caller: Caller) -> Result<Response, ApiError> {
    let Some(permit) = state.jobs.export_permit() else {
        let mut error = ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "busy",
            "another export is being built (one at a time); try again shortly",
        );
        error.retry_after = Some(5);
        return Err(error);
    };
    let scope = caller.scope();
    let stored = state.jobs.store().stored_bytes(&scope).await?;
    let bound = state.jobs.config().max_export_bytes;
    if stored > bound {
        return Err(ApiError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "export_too_large",
            format!(
                "these jobs hold {} MiB of stored data, more than one export may (--max-export-bytes \
                 = {} MiB); export the summaries CSV, or delete or gc old jobs first",
                stored >> 20,
                bound >> 20
            ),
        ));
    }
    let jobs = state.jobs.clone();
    let handle = tokio::runtime::Handle::current();
    let file = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        build_archive(&jobs, &scope, &handle)
    })
    .await
    .map_err(ApiError::internal)?
    .map_err(|e| ApiError::internal(format!("building the export: {e:#}")))?;
    let length = file.metadata().map(|m| m.len()).ok();
    let body = axum::body::Body::from_stream(tokio_util::io::ReaderStream::new(
        tokio::fs::File::from_std(file),
    ));
    let mut response = (
        [
            (header::CONTENT_TYPE, "application/zip"),
            (
                header::CONTENT_DISPOSITION,
                "attachment; filename=\"backstep-jobs.zip\"",
            ),
        ],
        body,
    )
        .into_response();
    if let Some(length) = length {
        response
            .headers_mut()
            .insert(header::CONTENT_LENGTH, length.into());
    }
    Ok(response)
}

/// Writes the archive into an unnamed temporary file (gone when it is closed) and answers
/// it, rewound.
fn build_archive(
    jobs: &crate::jobs::Jobs,
    scope: &Scope,
    runtime: &tokio::runtime::Handle,
) -> anyhow::Result<std::fs::File> {
    let file = tempfile::tempfile_in(jobs.data())?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .large_file(true);
    let mut summaries = summaries_header();
    // Paged by insertion order (see `summaries`): each job is one folder.
    let mut before = None;
    loop {
        let (page, next) = runtime.block_on(jobs.page(scope, EXPORT_PAGE, before))?;
        for listed in page {
            let id = listed.id;
            // The whole job (spec, bands, design) as it is now.
            let Some(record) = runtime.block_on(jobs.get(id))? else {
                continue; // deleted meanwhile
            };
            let finished = record.status.is_final();
            let ensemble = record.ensemble.is_some();
            let n = record.spec.as_ref().map_or(1, |spec| spec.sim.x0.len());
            let view = JobView::from(record);
            summaries.push_str(&summary_line(&view));
            let folder = match &view.owner {
                Some(owner) => format!("{}/{id}", owner.member),
                None => id.to_string(),
            };
            zip.start_file(format!("{folder}/job.json"), options)?;
            serde_json::to_writer_pretty(&mut zip, &view)?;
            if ensemble {
                if let Some(bands) = view.statistics.as_ref().and_then(|s| s.bands.as_ref()) {
                    zip.start_file(format!("{folder}/bands.csv"), options)?;
                    zip.write_all(crate::study::bands_csv(bands).as_bytes())?;
                }
            } else if finished {
                // A job that has just ended is in memory until its row is written.
                let columns = match jobs.live(id) {
                    Some(job) => Some(job.samples.snapshot()),
                    None => runtime.block_on(jobs.store().trajectory(id))?,
                };
                if let Some(columns) = columns {
                    zip.start_file(format!("{folder}/trajectory.csv"), options)?;
                    let mut out = std::io::BufWriter::new(&mut zip);
                    crate::csv::write_csv(&mut out, &crate::sim::column_names(n), &columns.0)?;
                    out.flush()?;
                }
            }
        }
        before = next;
        if before.is_none() {
            break;
        }
    }
    zip.start_file("summaries.csv", options)?;
    zip.write_all(summaries.as_bytes())?;
    let mut file = zip.finish()?;
    file.rewind()?;
    Ok(file)
}
