//! The OpenAPI description generated from the handlers and wire types; `api/openapi.yaml`
//! is this, committed (regenerate with `backstep openapi > api/openapi.yaml`).

use utoipa::OpenApi;

use super::error::{ErrorBody, ErrorDetail, ErrorInfo};
use super::wire::*;
use super::{auth, constants, housekeeping, lab, routes, stream};

#[derive(OpenApi)]
#[openapi(
    info(
        title = "backstep",
        description = "Simulation service for adaptive neural finite-time control of stochastic \
            pure-feedback systems (SPEC 5.4). SPEC x.y is section x.y of docs/SPEC.md in the \
            backstep source tree; the shapes are spelled out in docs/wire.md.",
        license(name = "MIT")
    ),
    paths(
        routes::submit,
        routes::validate,
        routes::list,
        routes::get,
        routes::cancel,
        routes::trajectory,
        housekeeping::summaries,
        housekeeping::archive,
        housekeeping::gc,
        stream::stream,
        routes::presets,
        routes::preset,
        routes::health,
        routes::metrics,
        constants::constants,
        auth::whoami,
        auth::create,
        auth::list,
        auth::get,
        auth::delete,
        lab::class,
        lab::replace_token,
    ),
    // The query enums are referenced by their parameters: listed here so that every
    // reference resolves (an OpenAPI fuzzer skipped them while they were missing).
    components(schemas(
        ErrorBody,
        ErrorInfo,
        ErrorDetail,
        Frame,
        TrajectoryFormat,
        StreamFormat,
    )),
    tags(
        (name = "jobs", description = "Submit, follow, cancel and fetch simulation jobs"),
        (name = "presets", description = "The paper's examples as ready-made specs"),
        (name = "operations", description = "Health, metrics and the constants clients share"),
        (name = "workspaces", description = "Teaching labs (SPEC 6.6): workspaces, tokens, who is signed in"),
    )
)]
pub struct ApiDoc;

/// The description as YAML, as committed in `api/openapi.yaml`.
pub fn openapi_yaml() -> String {
    ApiDoc::openapi()
        .to_yaml()
        .expect("the OpenAPI description serialises")
}
