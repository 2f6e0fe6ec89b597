//! Workspaces for teaching labs (SPEC 6.6) at the HTTP edge: with `--auth` every `/api`
//! route but `/api/health` needs a token (`Authorization: Bearer TOKEN`, or `?token=` for
//! websockets and download links); a job outside the caller's scope answers 404, as if it
//! did not exist. Without `--auth` every caller is [`Caller::Open`] and nothing changes.

use axum::extract::{FromRequestParts, Request, State};
use axum::http::request::Parts;
use axum::http::{header, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;
use uuid::Uuid;

use super::error::{ApiError, ErrorBody, JsonBody};
use super::wire::rfc3339;
use super::AppState;
use crate::jobs::owners::{Member, Quota, Role, Scope, TokenLookup, Workspace};
use crate::sim::validate::deserialisation_problem;
use crate::sim::Problem;

/// Who is calling, as its token says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Caller {
    /// The service runs without `--auth`.
    Open,
    /// The admin token (`BACKSTEP_ADMIN_TOKEN`).
    Admin,
    Member(Member),
}

impl Caller {
    /// Which jobs the caller sees.
    pub fn scope(&self) -> Scope {
        match self {
            Caller::Open | Caller::Admin => Scope::All,
            Caller::Member(member) => member.scope(),
        }
    }

    /// The workspace member whose quota and ownership a submission takes.
    pub fn member(&self) -> Option<&Member> {
        match self {
            Caller::Member(member) => Some(member),
            _ => None,
        }
    }
}

/// The caller the middleware found. A request the middleware let through without a
/// caller (with `--auth`, only `/api/health` and the dashboard's files) has none, and a
/// handler that asks for one answers 401: the check fails closed.
impl<S: Send + Sync> FromRequestParts<S> for Caller {
    type Rejection = Response;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Caller, Self::Rejection> {
        parts
            .extensions
            .get::<Caller>()
            .cloned()
            .ok_or_else(|| unauthorized("this route needs a token"))
    }
}

/// The admin's routes (workspaces, gc, metrics) take this extractor first: any other
/// member's token is answered 403 before anything else of the request is read. Without
/// `--auth` every caller is the open service's and passes.
#[derive(Debug, Clone, Copy)]
pub struct AdminOnly;

impl<S: Send + Sync> FromRequestParts<S> for AdminOnly {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<AdminOnly, ApiError> {
        let caller = match Caller::from_request_parts(parts, state).await {
            Ok(caller) => caller,
            Err(_) => return Err(unauthorized_error("this route needs a token")),
        };
        match caller {
            Caller::Open | Caller::Admin => Ok(AdminOnly),
            Caller::Member(_) => Err(ApiError::new(
                StatusCode::FORBIDDEN,
                "forbidden",
                format!("`{}` is for the admin token only", parts.uri.path()),
            )),
        }
    }
}

/// The workspace of a route `/api/workspaces/{id}/...` that its instructor may use as well
/// as the admin: the workspace id, once the caller is found to be the admin or that
/// workspace's instructor. Anyone else (a student, another workspace's instructor) is
/// answered 404, as if the workspace did not exist; without `--auth` too (no workspaces).
#[derive(Debug, Clone)]
pub struct InstructorOf(pub String);

impl<S: Send + Sync> FromRequestParts<S> for InstructorOf {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<InstructorOf, ApiError> {
        let caller = match Caller::from_request_parts(parts, state).await {
            Ok(caller) => caller,
            Err(_) => return Err(unauthorized_error("this route needs a token")),
        };
        let axum::extract::Path(params) =
            axum::extract::Path::<Vec<(String, String)>>::from_request_parts(parts, state)
                .await
                .map_err(|_| ApiError::not_found("no such workspace"))?;
        let Some((_, id)) = params.into_iter().find(|(name, _)| name == "id") else {
            return Err(ApiError::not_found("no such workspace"));
        };
        let allowed = match &caller {
            Caller::Admin => true,
            Caller::Member(member) => {
                member.role == Role::Instructor && member.owner.workspace == id
            }
            Caller::Open => false,
        };
        if allowed {
            Ok(InstructorOf(id))
        } else {
            Err(ApiError::not_found(format!("no workspace `{id}`")))
        }
    }
}

fn unauthorized_error(message: impl Into<String>) -> ApiError {
    ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", message)
}

fn unauthorized(message: impl Into<String>) -> Response {
    let mut response = unauthorized_error(message).into_response();
    response.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        header::HeaderValue::from_static("Bearer"),
    );
    response
}

/// Wrong tokens a client address may send in a burst, and how many a second after it.
pub const WRONG_TOKEN_BURST: f64 = 20.0;
pub const WRONG_TOKENS_PER_SECOND: f64 = 1.0;
/// Client addresses the throttle remembers at most; past that, those that are back to a
/// full burst are forgotten, and if none is, the oldest.
const THROTTLED_ADDRESSES: usize = 10_000;

/// Throttles wrong tokens per client address (a token bucket of [`WRONG_TOKEN_BURST`],
/// refilled at [`WRONG_TOKENS_PER_SECOND`]): past the burst, a request with a token that
/// is not the admin's is answered 429 with Retry-After, without looking the token up, until
/// the bucket refills. A right token costs nothing from the bucket.
#[derive(Debug, Default)]
pub struct Throttle {
    buckets: std::sync::Mutex<std::collections::HashMap<std::net::IpAddr, Bucket>>,
}

#[derive(Debug, Clone, Copy)]
struct Bucket {
    tokens: f64,
    at: std::time::Instant,
}

impl Bucket {
    fn refilled(self, now: std::time::Instant) -> f64 {
        (self.tokens + now.duration_since(self.at).as_secs_f64() * WRONG_TOKENS_PER_SECOND)
            .min(WRONG_TOKEN_BURST)
    }
}

impl Throttle {
    /// Seconds until `address` may try a token again; None when it may now.
    pub fn wait(&self, address: std::net::IpAddr) -> Option<u64> {
        let now = std::time::Instant::now();
        let buckets = self.buckets.lock().expect("throttle lock");
        let tokens = buckets.get(&address)?.refilled(now);
        (tokens < 1.0).then(|| ((1.0 - tokens) / WRONG_TOKENS_PER_SECOND).ceil().max(1.0) as u64)
    }

    /// Counts a wrong token from `address`.
    pub fn wrong(&self, address: std::net::IpAddr) {
        let now = std::time::Instant::now();
        let mut buckets = self.buckets.lock().expect("throttle lock");
        if buckets.len() >= THROTTLED_ADDRESSES && !buckets.contains_key(&address) {
            buckets.retain(|_, bucket| bucket.refilled(now) < WRONG_TOKEN_BURST);
            if buckets.len() >= THROTTLED_ADDRESSES {
                if let Some(oldest) = buckets.iter().min_by_key(|(_, b)| b.at).map(|(a, _)| *a) {
                    buckets.remove(&oldest);
                }
            }
        }
        let bucket = buckets.entry(address).or_insert(Bucket {
            tokens: WRONG_TOKEN_BURST,
            at: now,
        });
        *bucket = Bucket {
            tokens: bucket.refilled(now) - 1.0,
            at: now,
        };
    }
}

fn throttled(seconds: u64) -> Response {
    let mut response = ApiError::new(
        StatusCode::TOO_MANY_REQUESTS,
        "too_many_requests",
        format!("too many wrong tokens from this address: try again in {seconds} s"),
    )
    .into_response();
    if let Ok(value) = header::HeaderValue::from_str(&seconds.to_string()) {
        response.headers_mut().insert(header::RETRY_AFTER, value);
    }
    response
}

/// The token of a request: the bearer token, else `?token=`.
fn token_of(request: &Request) -> Option<String> {
    if let Some(value) = request.headers().get(header::AUTHORIZATION) {
        // The scheme's name is case-insensitive (RFC 7235 section 2.1).
        let value = value.to_str().ok()?.trim_start();
        let (scheme, token) = value.split_once(' ')?;
        return scheme
            .eq_ignore_ascii_case("bearer")
            .then(|| token.trim().to_string());
    }
    request.uri().query().and_then(|query| {
        query.split('&').find_map(|pair| {
            pair.strip_prefix("token=")
                .map(|token| token.trim().to_string())
        })
    })
}

/// The middleware: finds the caller, and hides the jobs outside its scope.
pub async fn authenticate(
    State(state): State<AppState>,
    mut request: Request,
    next: Next,
) -> Response {
    let path = request.uri().path().to_string();
    let Some(admin_token) = state.admin_token.as_deref() else {
        request.extensions_mut().insert(Caller::Open);
        return next.run(request).await;
    };
    if !(path == "/api" || path.starts_with("/api/") || path == "/metrics") || path == "/api/health"
    {
        return next.run(request).await;
    }
    let Some(token) = token_of(&request) else {
        return unauthorized(
            "this server needs a token: send `Authorization: Bearer TOKEN` \
             (or `?token=TOKEN` on websockets and download links)",
        );
    };
    let address = request
        .extensions()
        .get::<axum::extract::ConnectInfo<std::net::SocketAddr>>()
        .map(|info| info.0.ip());
    let caller = if !token.is_empty()
        && crate::jobs::owners::token_hash(&token) == crate::jobs::owners::token_hash(admin_token)
    {
        Caller::Admin
    } else {
        if let Some(seconds) = address.and_then(|address| state.throttle.wait(address)) {
            return throttled(seconds);
        }
        let lookup = state
            .jobs
            .store()
            .lookup_token(&token, state.jobs.now_ms())
            .await;
        if matches!(lookup, Ok(TokenLookup::Unknown | TokenLookup::Expired(_))) {
            if let Some(address) = address {
                state.throttle.wrong(address);
            }
        }
        match lookup {
            Ok(TokenLookup::Member(member)) => Caller::Member(member),
            Ok(TokenLookup::Unknown) => {
                return unauthorized(
                    "unknown token: it is not the admin's and belongs to no workspace \
                     (was the workspace deleted?)",
                )
            }
            Ok(TokenLookup::Expired(at)) => {
                return unauthorized(format!(
                    "this token expired at {}: ask the lab's admin for a new workspace",
                    rfc3339(at)
                ))
            }
            Err(error) => return ApiError::from(error).into_response(),
        }
    };
    // Which job a path names, and whether the caller sees it, is decided by the handler's
    // own extractor ([`JobId`]) on the decoded id, not here on the raw path.
    request.extensions_mut().insert(caller);
    next.run(request).await
}

/// Who the token of the request is.
#[derive(Debug, Serialize, ToSchema)]
pub struct WhoAmI {
    /// Whether the server runs with `--auth`.
    pub auth: bool,
    /// `admin`, `instructor` or `student`; null without `--auth`.
    pub role: Option<Role>,
    /// The workspace's id and name, for members.
    pub workspace: Option<String>,
    pub workspace_name: Option<String>,
    /// The member's name (`instructor`, `student-01`, ...).
    pub member: Option<String>,
}

/// Who is signed in.
#[utoipa::path(get, path = "/api/whoami", tag = "workspaces",
    responses(
        (status = 200, description = "The caller", body = WhoAmI),
        (status = 401, description = "With --auth: no token, or an unknown or expired one", body = ErrorBody),
    ))]
pub async fn whoami(State(state): State<AppState>, caller: Caller) -> Json<WhoAmI> {
    let auth = state.admin_token.is_some();
    Json(match caller {
        Caller::Open => WhoAmI {
            auth,
            role: None,
            workspace: None,
            workspace_name: None,
            member: None,
        },
        Caller::Admin => WhoAmI {
            auth,
            role: Some(Role::Admin),
            workspace: None,
            workspace_name: None,
            member: None,
        },
        Caller::Member(member) => WhoAmI {
            auth,
            role: Some(member.role),
            workspace: Some(member.owner.workspace),
            workspace_name: Some(member.workspace_name),
            member: Some(member.owner.member),
        },
    })
}

/// A workspace to create.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceRequest {
    /// A unique name, 1 to 64 letters, digits, `-` or `_`.
    pub name: String,
    /// Students (1 to 500), each with a token of its own.
    pub students: u32,
    /// The limits on each member; omitted fields take the defaults (max_running 1,
    /// max_queued 4, max_steps_per_job 100000000, max_samples_per_job 200001), null is none.
    #[serde(default)]
    pub quota: Option<Quota>,
    /// Days after which the tokens stop working; omitted: never.
    #[serde(default)]
    pub expires_in_days: Option<f64>,
    /// The lab exercises (of the server's `--presets`) the workspace offers, by name: its
    /// students see and submit only these. Omitted or null: every exercise.
    #[serde(default)]
    pub exercises: Option<Vec<String>>,
}

/// A workspace.
#[derive(Debug, Serialize, ToSchema)]
pub struct WorkspaceView {
    pub id: String,
    pub name: String,
    pub created_at: String,
    /// When the tokens stop working; null: never.
    pub expires_at: Option<String>,
    pub quota: Quota,
    /// `instructor`, then `student-01`, ...
    pub members: Vec<String>,
    /// The lab exercises it offers; null: every exercise of the server.
    pub exercises: Option<Vec<String>>,
}

impl From<Workspace> for WorkspaceView {
    fn from(w: Workspace) -> WorkspaceView {
        WorkspaceView {
            id: w.id,
            name: w.name,
            created_at: rfc3339(w.created_at),
            expires_at: w.expires_at.map(rfc3339),
            quota: w.quota,
            members: w.members,
            exercises: w.exercises,
        }
    }
}

/// A new workspace and its tokens, shown this once.
#[derive(Debug, Serialize, ToSchema)]
pub struct WorkspaceCreated {
    #[serde(flatten)]
    pub workspace: WorkspaceView,
    pub instructor_token: String,
    /// One per student, in the order of `members` after `instructor`.
    pub student_tokens: Vec<String>,
}

/// Every workspace.
#[derive(Debug, Serialize, ToSchema)]
pub struct WorkspaceList {
    pub workspaces: Vec<WorkspaceView>,
}

fn invalid_field(path: &str, reason: String) -> ApiError {
    invalid_detail(Problem::new(path, reason))
}

/// [`invalid_field`] with the kinds a problem names.
fn invalid_detail(problem: Problem) -> ApiError {
    let (path, reason) = (problem.path.clone(), problem.reason.clone());
    let mut error = ApiError::new(
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_workspace",
        format!("the workspace was rejected: {path}: {reason}"),
    );
    error.details.push(problem.into());
    error
}

/// Create a workspace with an instructor token and one token per student (admin only).
#[utoipa::path(post, path = "/api/workspaces", tag = "workspaces",
    request_body = WorkspaceRequest,
    responses(
        (status = 201, description = "The workspace and its tokens (shown this once)", body = WorkspaceCreated),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 401, description = "No token, or an unknown or expired one", body = ErrorBody),
        (status = 403, description = "Not the admin token", body = ErrorBody),
        (status = 404, description = "The server runs without --auth", body = ErrorBody),
        (status = 413, description = "Body over 256 KiB", body = ErrorBody),
        (status = 415, description = "No JSON content type", body = ErrorBody),
        (status = 409, description = "A workspace of that name exists", body = ErrorBody),
        (status = 422, description = "A field out of range, named", body = ErrorBody),
    ))]
pub async fn create(
    _: AdminOnly,
    State(state): State<AppState>,
    JsonBody(body): JsonBody,
) -> Result<Response, ApiError> {
    require_auth(&state)?;
    let request: WorkspaceRequest = serde_path_to_error::deserialize(&body).map_err(|e| {
        let path = e.path().to_string();
        invalid_detail(deserialisation_problem(
            if path == "." { "(body)" } else { &path },
            e.into_inner().to_string(),
        ))
    })?;
    let name_ok = (1..=64).contains(&request.name.len())
        && request
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if !name_ok {
        return Err(invalid_field(
            "name",
            format!(
                "must be 1 to 64 letters, digits, `-` or `_` (got `{}`)",
                request.name
            ),
        ));
    }
    if !(1..=500).contains(&request.students) {
        return Err(invalid_field(
            "students",
            format!("must be 1 to 500 (got {})", request.students),
        ));
    }
    let expires_at = match request.expires_in_days {
        None => None,
        Some(days) if days.is_finite() && days > 0.0 && days <= 3650.0 => {
            Some(state.jobs.now_ms() + (days * 86_400_000.0) as i64)
        }
        Some(days) => {
            return Err(invalid_field(
                "expires_in_days",
                format!("must be > 0 and at most 3650 (got {days})"),
            ))
        }
    };
    if let Some(names) = &request.exercises {
        let labs = &state.jobs.config().presets;
        for (k, name) in names.iter().enumerate() {
            if !labs.iter().any(|lab| &lab.name == name) {
                let known: Vec<&str> = labs.iter().map(|lab| lab.name.as_str()).collect();
                return Err(invalid_field(
                    &format!("exercises[{k}]"),
                    if known.is_empty() {
                        format!("no exercise `{name}`: this server has no --presets folder")
                    } else {
                        format!("no exercise `{name}`: one of {}", known.join(", "))
                    },
                ));
            }
            if names[..k].contains(name) {
                return Err(invalid_field(
                    &format!("exercises[{k}]"),
                    format!("`{name}` is listed twice"),
                ));
            }
        }
    }
    let quota = request.quota.unwrap_or_default();
    let Some(created) = state
        .jobs
        .store()
        .create_workspace(
            &request.name,
            request.students,
            &quota,
            expires_at,
            request.exercises.as_deref(),
        )
        .await?
    else {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            "conflict",
            format!("a workspace named `{}` exists already", request.name),
        ));
    };
    let location = format!("/api/workspaces/{}", created.workspace.id);
    let body = WorkspaceCreated {
        workspace: created.workspace.into(),
        instructor_token: created.instructor_token,
        student_tokens: created.student_tokens,
    };
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(body),
    )
        .into_response())
}

fn require_auth(state: &AppState) -> Result<(), ApiError> {
    if state.admin_token.is_none() {
        return Err(ApiError::not_found(
            "this server runs without --auth: it has no workspaces",
        ));
    }
    Ok(())
}

/// Every workspace (admin only).
#[utoipa::path(get, path = "/api/workspaces", tag = "workspaces",
    responses(
        (status = 200, description = "The workspaces, oldest first", body = WorkspaceList),
        (status = 401, description = "No token, or an unknown or expired one", body = ErrorBody),
        (status = 403, description = "Not the admin token", body = ErrorBody),
        (status = 404, description = "The server runs without --auth", body = ErrorBody),
    ))]
pub async fn list(
    _: AdminOnly,
    State(state): State<AppState>,
) -> Result<Json<WorkspaceList>, ApiError> {
    require_auth(&state)?;
    let workspaces = state.jobs.store().workspaces().await?;
    Ok(Json(WorkspaceList {
        workspaces: workspaces.into_iter().map(Into::into).collect(),
    }))
}

/// One workspace (admin only).
#[utoipa::path(get, path = "/api/workspaces/{id}", tag = "workspaces",
    params(("id" = String, Path, description = "Workspace id")),
    responses(
        (status = 200, description = "The workspace", body = WorkspaceView),
        (status = 401, description = "No token, or an unknown or expired one", body = ErrorBody),
        (status = 403, description = "Not the admin token", body = ErrorBody),
        (status = 404, description = "No such workspace", body = ErrorBody),
    ))]
pub async fn get(
    _: AdminOnly,
    State(state): State<AppState>,
    axum::extract::Path(id): axum::extract::Path<String>,
) -> Result<Json<WorkspaceView>, ApiError> {
    require_auth(&state)?;
    match state.jobs.store().workspace(&id).await? {
        Some(workspace) => Ok(Json(workspace.into())),
        None => Err(ApiError::not_found(format!("no workspace `{id}`"))),
    }
}

/// Delete a workspace: its tokens stop working at once; its jobs stay, for the admin.
#[utoipa::path(delete, path = "/api/workspaces/{id}", tag = "workspaces",
    params(("id" = String, Path, description = "Workspace id")),
    responses(
        (status = 204, description = "Deleted"),
        (status = 401, description = "No token, or an unknown or expired one", body = ErrorBody),
        (status = 403, description = "Not the admin token", body = ErrorBody),
        (status = 404, description = "No such workspace", body = ErrorBody),
    ))]
pub async fn delete(
    _: AdminOnly,
    State(state): State<AppState>,
    axum::extract::Path(id): axum::extract::Path<String>,
) -> Result<StatusCode, ApiError> {
    require_auth(&state)?;
    if state.jobs.store().delete_workspace(&id).await? {
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(ApiError::not_found(format!("no workspace `{id}`")))
    }
}

/// The `{id}` of a job path, as the handler uses it: percent-decoded by axum's `Path`, then
/// parsed as a UUID, and only then checked against the caller's scope (SPEC 6.6). This is
/// the one place that decides which job a request names and whether its caller may see
/// it, so no spelling of an id (percent-encoded, upper case, braced, without hyphens) can
/// reach a handler past the check. An id that is not a UUID, or a job outside the caller's
/// scope, answers 404 as if it did not exist.
#[derive(Debug, Clone, Copy)]
pub struct JobId(pub Uuid);

impl FromRequestParts<super::AppState> for JobId {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &super::AppState,
    ) -> Result<Self, Self::Rejection> {
        // A route with more than one parameter names the job first (`{id}`).
        let params =
            match axum::extract::Path::<Vec<(String, String)>>::from_request_parts(parts, state)
                .await
            {
                Ok(axum::extract::Path(params)) => params,
                Err(axum::extract::rejection::PathRejection::FailedToDeserializePathParams(e)) => {
                    return Err(ApiError::bad_request(e.body_text()))
                }
                Err(other) => return Err(ApiError::internal(other.body_text())),
            };
        let Some((_, text)) = params.into_iter().find(|(name, _)| name == "id") else {
            return Err(ApiError::internal("a job route without `{id}`"));
        };
        let id = Uuid::parse_str(&text).map_err(|_| ApiError::job_not_found(&text))?;
        let scope = match parts.extensions.get::<Caller>() {
            Some(caller) => caller.scope(),
            // No caller: the middleware did not authenticate this request; fail closed.
            None => return Err(ApiError::job_not_found(id)),
        };
        if scope != crate::jobs::owners::Scope::All {
            match state.jobs.owner_of(id).await {
                Ok(Some(owner)) if !scope.sees(owner.as_ref()) => {
                    return Err(ApiError::job_not_found(id))
                }
                Ok(_) => {}
                Err(error) => return Err(ApiError::from(error)),
            }
        }
        Ok(JobId(id))
    }
}
