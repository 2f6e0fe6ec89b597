//! The lab at the HTTP edge (SPEC 6.6): what a job changed against its preset and how it
//! meets its exercise's goal, added to every job the API shows, and the instructor's class
//! table and token replacement.

use std::collections::{BTreeMap, HashMap};
use std::sync::OnceLock;

use axum::extract::State;
use axum::Json;
use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

use super::auth::InstructorOf;
use super::error::{ApiError, ErrorBody};
use super::wire::JobView;
use super::AppState;
use crate::jobs::owners::Scope;
use crate::jobs::JobRecord;
use crate::lab::{self, Change, Grade};
use crate::presets::LabPresets;
use crate::sim::{self, SpecInput};

/// A full spec is compared with the built-in preset of the same plant it differs least
/// from, when it differs from it in at most this many fields; else it names no changes.
const CLOSE_ENOUGH: usize = 12;

/// The built-in presets' specs, normalised (defaults written out), made once.
fn builtins() -> &'static Vec<(String, Value)> {
    static BUILTINS: OnceLock<Vec<(String, Value)>> = OnceLock::new();
    BUILTINS.get_or_init(|| {
        sim::presets::PRESETS
            .iter()
            .filter_map(|preset| {
                let body = serde_json::json!({ "preset": preset.name });
                let resolved = sim::resolve_request(&body).ok()?;
                Some((
                    preset.name.to_string(),
                    lab::normalised(&resolved.document)?,
                ))
            })
            .collect()
    })
}

/// The preset a job is compared with, and what it changed.
fn changes(
    preset: Option<&str>,
    spec: &SpecInput,
    presets: &LabPresets,
) -> Option<(String, Vec<Change>)> {
    let document = serde_json::to_value(spec).ok()?;
    if let Some(name) = preset {
        let baseline = match presets.get(name) {
            Some(lab) => lab::normalised(&lab.document)?,
            None => builtins().iter().find(|(n, _)| n == name)?.1.clone(),
        };
        return Some((name.to_string(), lab::changes(&baseline, &document)));
    }
    // A spec of another plant is no preset's: none of its changes may be under `plant`.
    builtins()
        .iter()
        .map(|(name, baseline)| (name.clone(), lab::changes(baseline, &document)))
        .filter(|(_, changes)| !changes.iter().any(|c| c.path.starts_with("plant")))
        .min_by_key(|(_, changes)| changes.len())
        .filter(|(_, changes)| changes.len() <= CLOSE_ENOUGH)
}

/// The grade of a job of an exercise with a goal; None for other jobs and while it runs.
pub fn grade(view: &JobView, presets: &LabPresets) -> Option<Grade> {
    let goal = presets.get(view.preset.as_deref()?)?.goal.as_ref()?;
    lab::grade(
        goal,
        view.status,
        view.summary.as_ref(),
        view.statistics.as_ref(),
    )
}

/// Adds `goal`, `changes` and `changes_against` to a job. `spec` is the job's (listings
/// pass it from the store, as they show none).
pub fn annotate(view: &mut JobView, spec: Option<&SpecInput>, presets: &LabPresets) {
    view.goal = grade(view, presets);
    let spec = spec.or(view.spec.as_ref());
    if let Some((against, list)) =
        spec.and_then(|spec| changes(view.preset.as_deref(), spec, presets))
    {
        view.changes = Some(list);
        view.changes_against = Some(against);
    }
}

/// A job as the API shows it: its view with the lab's fields, made on a blocking thread
/// (the spec is serialised and compared field by field).
pub async fn view(state: &AppState, record: JobRecord) -> Result<JobView, ApiError> {
    let presets = std::sync::Arc::clone(&state.jobs.config().presets);
    tokio::task::spawn_blocking(move || {
        let mut view = JobView::from(record);
        annotate(&mut view, None, &presets);
        view
    })
    .await
    .map_err(|e| ApiError::internal(format!("job view: {e}")))
}

/// A page of jobs as the API lists them: each with the lab's fields, from the specs the
/// store holds for them.
pub async fn views(state: &AppState, records: Vec<JobRecord>) -> Result<Vec<JobView>, ApiError> {
    let ids: Vec<_> = records.iter().map(|r| r.id).collect();
    let specs = state.jobs.store().specs(&ids).await?;
    let presets = std::sync::Arc::clone(&state.jobs.config().presets);
    tokio::task::spawn_blocking(move || {
        records
            .into_iter()
            .map(|record| {
                let spec = specs.get(&record.id);
                let mut view = JobView::from(record);
                annotate(&mut view, spec, &presets);
                view
            })
            .collect()
    })
    .await
    .map_err(|e| ApiError::internal(format!("job list: {e}")))
}

/// One student's line of the class table.
#[derive(Debug, Serialize, ToSchema)]
pub struct ClassMember {
    pub member: String,
    /// Jobs submitted.
    pub runs: u64,
    /// The latest submission or end of one of its jobs (RFC 3339); null before its first.
    pub last_active: Option<String>,
    /// For each exercise with a goal: whether a job passed it, and the best graded job.
    #[schema(value_type = Object)]
    pub exercises: BTreeMap<String, ExerciseProgress>,
}

/// How far a student got with one exercise.
#[derive(Debug, Serialize, ToSchema)]
pub struct ExerciseProgress {
    pub passed: bool,
    /// Graded jobs of the exercise.
    pub graded: u64,
    /// The best graded job (passed, else the most checks held, else the latest); null
    /// before the first graded job.
    pub best: Option<BestRun>,
}

/// The best job of a student for an exercise.
#[derive(Debug, Serialize, ToSchema)]
pub struct BestRun {
    pub job: uuid::Uuid,
    pub created_at: String,
    pub grade: Grade,
    /// What the job changed against the exercise (from its listing: absent here).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub changes: Option<Vec<Change>>,
}

/// `GET /api/workspaces/{id}/class`.
#[derive(Debug, Serialize, ToSchema)]
pub struct ClassTable {
    pub workspace: String,
    pub name: String,
    /// The exercises with a goal, by name, with their titles.
    #[schema(value_type = Object)]
    pub exercises: BTreeMap<String, String>,
    /// Every student of the workspace, in order, those who have not started too.
    pub students: Vec<ClassMember>,
}

/// The most jobs of a workspace the class table reads.
const CLASS_JOBS: u32 = 100_000;

/// The class of a workspace: every student with its runs, last activity and, for each
/// exercise with a goal, its best result. For the admin and that workspace's instructor.
#[utoipa::path(get, path = "/api/workspaces/{id}/class", tag = "workspaces",
    params(("id" = String, Path, description = "Workspace id")),
    responses(
        (status = 200, description = "The class table", body = ClassTable),
        (status = 401, description = "No token, or an unknown or expired one", body = ErrorBody),
        (status = 404, description = "No such workspace, or not the caller's to see", body = ErrorBody),
    ))]
pub async fn class(
    InstructorOf(id): InstructorOf,
    State(state): State<AppState>,
) -> Result<Json<ClassTable>, ApiError> {
    let Some(workspace) = state.jobs.store().workspace(&id).await? else {
        return Err(ApiError::not_found(format!("no workspace `{id}`")));
    };
    let scope = Scope::Workspace(id.clone());
    let mut records = Vec::new();
    let mut offset = 0;
    loop {
        let (page, total) = state.jobs.list(&scope, 1000, offset).await?;
        let n = page.len() as u32;
        records.extend(page);
        offset += n;
        if n == 0 || u64::from(offset) >= total || offset >= CLASS_JOBS {
            break;
        }
    }
    let presets = std::sync::Arc::clone(&state.jobs.config().presets);
    let table = tokio::task::spawn_blocking(move || {
        let offered = workspace.exercises.clone();
        let exercises: BTreeMap<String, String> = presets
            .iter()
            .filter(|p| p.goal.is_some())
            .filter(|p| offered.as_ref().is_none_or(|names| names.contains(&p.name)))
            .map(|p| (p.name.clone(), p.title.clone()))
            .collect();
        let mut by_member: HashMap<String, Vec<JobView>> = HashMap::new();
        for record in records {
            let Some(member) = record.owner.as_ref().map(|o| o.member.clone()) else {
                continue;
            };
            let mut view = JobView::from(record);
            view.goal = grade(&view, &presets);
            by_member.entry(member).or_default().push(view);
        }
        let students = workspace
            .members
            .iter()
            .filter(|m| m.as_str() != "instructor")
            .map(|member| {
                let jobs = by_member.remove(member).unwrap_or_default();
                let last_active = jobs
                    .iter()
                    .flat_map(|j| [Some(j.created_at.clone()), j.finished_at.clone()])
                    .flatten()
                    .max();
                let exercises = exercises
                    .keys()
                    .map(|name| {
                        let graded: Vec<&JobView> = jobs
                            .iter()
                            .filter(|j| j.preset.as_deref() == Some(name))
                            .filter(|j| j.goal.as_ref().is_some_and(|g| g.graded))
                            .collect();
                        // Jobs come newest first: the first of the best is the latest.
                        let best = graded.iter().copied().max_by_key(|j| {
                            let g = j.goal.as_ref().expect("graded");
                            (
                                g.passed == Some(true),
                                g.checks_ok(),
                                std::cmp::Reverse(j.created_at.clone()),
                            )
                        });
                        let progress = ExerciseProgress {
                            passed: graded
                                .iter()
                                .any(|j| j.goal.as_ref().is_some_and(|g| g.passed == Some(true))),
                            graded: graded.len() as u64,
                            best: best.map(|j| BestRun {
                                job: j.id,
                                created_at: j.created_at.clone(),
                                grade: j.goal.clone().expect("graded"),
                                changes: None,
                            }),
                        };
                        (name.clone(), progress)
                    })
                    .collect();
                ClassMember {
                    member: member.clone(),
                    runs: jobs.len() as u64,
                    last_active,
                    exercises,
                }
            })
            .collect();
        ClassTable {
            workspace: workspace.id.clone(),
            name: workspace.name.clone(),
            exercises,
            students,
        }
    })
    .await
    .map_err(|e| ApiError::internal(format!("class table: {e}")))?;
    Ok(Json(table))
}

/// A member's new token.
#[derive(Debug, Serialize, ToSchema)]
pub struct NewToken {
    pub member: String,
    /// Shown this once; the member's old token stopped working.
    pub token: String,
}

/// Revoke a member's token and give it a new one (a token that leaked, a student who lost
/// the sheet): the old token stops at once. For the admin and that workspace's instructor.
#[utoipa::path(post, path = "/api/workspaces/{id}/members/{member}/token", tag = "workspaces",
    params(("id" = String, Path, description = "Workspace id"),
           ("member" = String, Path, description = "Member (`student-01`, ...)")),
    responses(
        (status = 200, description = "The member's new token", body = NewToken),
        (status = 401, description = "No token, or an unknown or expired one", body = ErrorBody),
        (status = 404, description = "No such workspace or member, or not the caller's", body = ErrorBody),
    ))]
pub async fn replace_token(
    InstructorOf(id): InstructorOf,
    State(state): State<AppState>,
    path: axum::extract::Path<(String, String)>,
) -> Result<Json<NewToken>, ApiError> {
    let member = path.0 .1;
    match state.jobs.store().replace_token(&id, &member).await? {
        Some(token) => Ok(Json(NewToken { member, token })),
        None => Err(ApiError::not_found(format!(
            "no member `{member}` in workspace `{id}`"
        ))),
    }
}
