//! The one error type of the API, its JSON shape (docs/wire.md, "Errors"), and the
//! extractors whose rejections turn into it.

use axum::extract::rejection::{JsonRejection, QueryRejection};
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

use crate::jobs::SubmitError;
use crate::sim::validate::Expected;
use crate::sim::Problem;

/// The body of every error answer.
#[derive(Debug, Serialize, ToSchema)]
pub struct ErrorBody {
    pub error: ErrorInfo,
}

/// What went wrong.
#[derive(Debug, Serialize, ToSchema)]
pub struct ErrorInfo {
    /// `malformed_json`, `invalid_spec`, `limit_exceeded`, `not_found`,
    /// `payload_too_large`, `unsupported_media_type`, `bad_request`, `method_not_allowed`,
    /// `queue_full`, `busy`, `insufficient_storage`, `shutting_down` or `internal`.
    pub code: String,
    /// One sentence for a person.
    pub message: String,
    /// One entry per problem, with its field path (empty for errors without one).
    pub details: Vec<ErrorDetail>,
}

/// One problem, where it is and why.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ErrorDetail {
    /// Field path: dotted fields with bracketed 0-based indexes, e.g. `controller.kb[1]`.
    pub path: String,
    pub reason: String,
    /// What the field should hold, where it is known: a JSON kind (`number`, `integer`,
    /// `unsigned integer`, `boolean`, `string`, `array`, `object`), or the names allowed
    /// there (an object's fields for an unknown field, an enum's variants, the presets; for
    /// a missing field, its name).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expected: Option<Expected>,
    /// What the field held, where it is known: a JSON kind (`number`, `boolean`, `string`,
    /// `array`, `object`, `null`), `unknown field`, `unknown variant` or `missing field`.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(example = "string")]
    pub received: Option<String>,
}

impl ErrorDetail {
    /// A problem without kinds: its path and reason.
    pub fn new(path: impl Into<String>, reason: impl Into<String>) -> ErrorDetail {
        ErrorDetail::from(Problem::new(path, reason))
    }
}

impl From<Problem> for ErrorDetail {
    fn from(problem: Problem) -> ErrorDetail {
        ErrorDetail {
            path: problem.path,
            reason: problem.reason,
            expected: problem.expected,
            received: problem.received,
        }
    }
}

/// An error answer of the API.
#[derive(Debug)]
pub struct ApiError {
    pub status: StatusCode,
    pub code: &'static str,
    pub message: String,
    pub details: Vec<ErrorDetail>,
    /// Seconds for the `Retry-After` header of a 503.
    pub retry_after: Option<u64>,
}

impl ApiError {
    pub fn new(status: StatusCode, code: &'static str, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            code,
            message: message.into(),
            details: Vec::new(),
            retry_after: None,
        }
    }

    pub fn not_found(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::NOT_FOUND, "not_found", message)
    }

    /// A body over [`super::BODY_LIMIT`].
    pub fn payload_too_large() -> ApiError {
        ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "payload_too_large",
            format!(
                "the body is larger than the limit of {} KiB",
                super::BODY_LIMIT / 1024
            ),
        )
    }

    pub fn job_not_found(id: impl std::fmt::Display) -> ApiError {
        ApiError::not_found(format!("no job `{id}`"))
    }

    pub fn bad_request(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::BAD_REQUEST, "bad_request", message)
    }

    /// 422 with every problem; `limit_exceeded` when a service limit is among them.
    pub fn invalid(problems: Vec<Problem>) -> ApiError {
        let limit = problems.iter().any(|p| p.limit);
        let (code, lead) = if limit {
            ("limit_exceeded", "the job exceeds a service limit")
        } else {
            ("invalid_spec", "the spec is invalid")
        };
        let message = match problems.as_slice() {
            [only] => format!("{lead}: {only}"),
            _ => format!("{lead}: {} problems", problems.len()),
        };
        ApiError {
            details: problems.into_iter().map(ErrorDetail::from).collect(),
            ..ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, code, message)
        }
    }

    /// An opaque 500: the cause goes to the log, never to the client.
    pub fn internal(cause: impl std::fmt::Display) -> ApiError {
        tracing::error!(%cause, "internal error");
        ApiError::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal",
            "internal error; the server log has the details",
        )
    }

    fn unavailable(code: &'static str, message: String, retry_after: u64) -> ApiError {
        ApiError {
            retry_after: Some(retry_after),
            ..ApiError::new(StatusCode::SERVICE_UNAVAILABLE, code, message)
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = ErrorBody {
            error: ErrorInfo {
                code: self.code.to_string(),
                message: self.message,
                details: self.details,
            },
        };
        let mut response = (self.status, axum::Json(body)).into_response();
        if let Some(seconds) = self.retry_after {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(seconds));
        }
        response
    }
}

impl From<sqlx::Error> for ApiError {
    fn from(error: sqlx::Error) -> ApiError {
        ApiError::internal(format!("database: {error}"))
    }
}

impl From<SubmitError> for ApiError {
    fn from(error: SubmitError) -> ApiError {
        match error {
            SubmitError::Invalid(problems) => ApiError::invalid(problems),
            SubmitError::QueueFull { capacity } => ApiError::unavailable(
                "queue_full",
                format!("the job queue is full ({capacity} jobs waiting); try again shortly"),
                1,
            ),
            SubmitError::ShuttingDown => ApiError::unavailable(
                "shutting_down",
                "the server is shutting down and takes no new jobs".into(),
                5,
            ),
            SubmitError::Storage(error) => error.into(),
            SubmitError::Internal(cause) => ApiError::internal(cause),
            SubmitError::NotFound => ApiError::not_found("no such job"),
            SubmitError::InsufficientStorage { free, needed } => ApiError::new(
                StatusCode::INSUFFICIENT_STORAGE,
                "insufficient_storage",
                format!(
                    "the server's disk is nearly full ({} MiB free; this job needs {} MiB with \
                     the reserve of --min-free-disk); try again later or ask the operator",
                    free >> 20,
                    needed >> 20
                ),
            ),
            SubmitError::DatabaseFull(cause) => ApiError::new(
                StatusCode::INSUFFICIENT_STORAGE,
                "insufficient_storage",
                format!(
                    "the server's database is full ({cause}); try again later or ask the \
                     operator to free space (`backstep gc`, or a larger --max-db-bytes)"
                ),
            ),
            SubmitError::Busy { readers } => ApiError::unavailable(
                "busy",
                format!(
                    "{readers} finished trajectories are being read at once, the most the \
                     server holds (--max-readers); try again shortly"
                ),
                2,
            ),
            SubmitError::Quota(exceeded) => {
                let mut error = ApiError::new(
                    StatusCode::TOO_MANY_REQUESTS,
                    "quota_exceeded",
                    exceeded.to_string(),
                );
                error.details.push(ErrorDetail::new(
                    exceeded.limit,
                    format!("at most {}, asked {}", exceeded.allowed, exceeded.asked),
                ));
                // Waiting helps only when the member's queue is full.
                if exceeded.limit == "max_queued" {
                    error.retry_after = Some(10);
                }
                error
            }
        }
    }
}

impl From<JsonRejection> for ApiError {
    fn from(rejection: JsonRejection) -> ApiError {
        match rejection {
            JsonRejection::JsonSyntaxError(e) => ApiError::new(
                StatusCode::BAD_REQUEST,
                "malformed_json",
                format!("the body is not valid JSON: {}", e.body_text()),
            ),
            JsonRejection::JsonDataError(e) => ApiError::new(
                StatusCode::BAD_REQUEST,
                "malformed_json",
                format!("the body is not a JSON value: {}", e.body_text()),
            ),
            JsonRejection::MissingJsonContentType(_) => ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_media_type",
                "send the body with `Content-Type: application/json`",
            ),
            JsonRejection::BytesRejection(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => {
                ApiError::payload_too_large()
            }
            other => ApiError::bad_request(format!("reading the body: {}", other.body_text())),
        }
    }
}

/// A JSON body, any JSON value; its rejections are [`ApiError`]s.
#[derive(Debug)]
pub struct JsonBody(pub Value);

impl<S: Send + Sync> FromRequest<S> for JsonBody {
    type Rejection = ApiError;

    async fn from_request(request: Request, state: &S) -> Result<Self, Self::Rejection> {
        let axum::Json(value) = axum::Json::<Value>::from_request(request, state).await?;
        Ok(JsonBody(value))
    }
}

/// Query parameters; malformed ones are a 400 `bad_request`.
#[derive(Debug)]
pub struct QueryParams<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for QueryParams<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|axum::extract::Query(value)| QueryParams(value))
            .map_err(|rejection: QueryRejection| {
                ApiError::bad_request(format!("query parameters: {}", rejection.body_text()))
            })
    }
}

/// Answers 413 at once to a request whose `Content-Length` says its body is over
/// [`super::BODY_LIMIT`], before anything waits for that body.
pub async fn refuse_oversized(request: Request, next: axum::middleware::Next) -> Response {
    let declared = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|value| value.to_str().ok())
        .and_then(|value| value.trim().parse::<u64>().ok());
    if declared.is_some_and(|length| length > super::BODY_LIMIT as u64) {
        return ApiError::payload_too_large().into_response();
    }
    next.run(request).await
}
