//! The dashboard's files: `static/` (uPlot's distribution files under `static/vendor/uplot/`
//! included) embedded in the binary at build time, so that the service works from any
//! folder with no npm step; or, with `--static DIR`, a working tree served from disk for
//! development. A dashboard that cannot draw is said so in words, at start and on its page.

use std::path::PathBuf;

use axum::body::Body;
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use rust_embed::RustEmbed;

use super::AppState;

/// `static/` as it was when the binary was built (`build.rs` rebuilds when it changes).
#[derive(RustEmbed)]
#[folder = "static/"]
struct Embedded;

/// The files without which the dashboard cannot start or draw.
pub const REQUIRED: &[&str] = &[
    "index.html",
    "app.css",
    "js/app.js",
    "vendor/uplot/uPlot.iife.min.js",
    "vendor/uplot/uPlot.min.css",
];

/// Where the dashboard's files come from: the files embedded at build time (the default),
/// or a folder on disk (`--static DIR`); uPlot's files from `vendor` when given
/// (`--vendor DIR`) instead of `vendor/uplot/` of the dashboard.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Assets {
    pub root: Option<PathBuf>,
    pub vendor: Option<PathBuf>,
}

impl Assets {
    /// The files embedded in the binary.
    pub fn embedded() -> Assets {
        Assets::default()
    }

    fn place<'a>(&self, file: &'a str) -> Result<PathBuf, &'a str> {
        match (file.strip_prefix("vendor/uplot/"), &self.vendor, &self.root) {
            (Some(rest), Some(vendor), _) => Ok(vendor.join(rest)),
            (_, _, Some(root)) => Ok(root.join(file)),
            _ => Err(file),
        }
    }

    /// The required files this source lacks.
    pub fn missing(&self) -> Vec<&'static str> {
        REQUIRED
            .iter()
            .copied()
            .filter(|file| match self.place(file) {
                Ok(path) => !path.is_file(),
                Err(file) => Embedded::get(file).is_none(),
            })
            .collect()
    }

    /// Says in the log where the dashboard comes from, and what it lacks.
    pub fn log_start(&self) {
        let missing = self.missing();
        let shown = |dir: &Option<PathBuf>, default: &str| {
            dir.as_ref()
                .map_or_else(|| default.to_string(), |d| d.display().to_string())
        };
        let source = shown(&self.root, "embedded in the binary");
        let uplot = shown(&self.vendor, "beside the dashboard");
        if missing.is_empty() {
            tracing::info!(%source, %uplot, "dashboard files");
        } else {
            tracing::error!(
                %source,
                %uplot,
                missing = %missing.join(", "),
                "the dashboard cannot draw: files are missing; its page says so"
            );
        }
    }

    /// One file of the dashboard: its bytes, content type and, when embedded, its ETag.
    async fn read(&self, file: &str) -> Option<(Body, String, Option<String>)> {
        match self.place(file) {
            Ok(path) => {
                let bytes = tokio::fs::read(&path).await.ok()?;
                let mime = mime_guess::from_path(&path).first_or_octet_stream();
                Some((Body::from(bytes), mime.to_string(), None))
            }
            Err(file) => {
                let embedded = Embedded::get(file)?;
                let hash: String = embedded
                    .metadata
                    .sha256_hash()
                    .iter()
                    .map(|b| format!("{b:02x}"))
                    .collect();
                let mime = embedded.metadata.mimetype().to_string();
                Some((
                    Body::from(embedded.data.into_owned()),
                    mime,
                    Some(format!("\"{hash}\"")),
                ))
            }
        }
    }
}

/// Whether a request path is safe to map onto the dashboard's files: no `..`, no
/// backslashes, no empty or hidden components.
fn clean(path: &str) -> Option<String> {
    let path = path.trim_start_matches('/');
    let file = if path.is_empty() || path.ends_with('/') {
        format!("{path}index.html")
    } else {
        path.to_string()
    };
    let safe = file
        .split('/')
        .all(|part| !part.is_empty() && !part.starts_with('.') && !part.contains('\\'));
    safe.then_some(file)
}

/// The page shown instead of the dashboard when required files are missing.
fn missing_page(missing: &[&str]) -> Response {
    let items: String = missing
        .iter()
        .map(|file| format!("<li><code>{file}</code></li>"))
        .collect();
    let body = format!(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>backstep: the dashboard cannot start</title></head><body>\
         <h1>The dashboard cannot start</h1>\
         <p>This backstep server lacks files the dashboard needs:</p><ul>{items}</ul>\
         <p>The binary embeds <code>static/</code> (uPlot included, under \
         <code>static/vendor/uplot/</code>) when it is built; a <code>--static</code> or \
         <code>--vendor</code> folder given at start must hold the same files. Start the \
         server without those options, or rebuild it from a complete source tree. The API \
         works regardless: <a href=\"/docs\">/docs</a>.</p></body></html>"
    );
    (
        StatusCode::SERVICE_UNAVAILABLE,
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        body,
    )
        .into_response()
}

/// `GET /` and every path that is not an API route: a file of the dashboard.
pub async fn serve(State(state): State<AppState>, uri: Uri, headers: HeaderMap) -> Response {
    let Some(file) = clean(uri.path()) else {
        return (StatusCode::NOT_FOUND, "no such file").into_response();
    };
    if file == "index.html" {
        let missing = state.assets.missing();
        if !missing.is_empty() {
            return missing_page(&missing);
        }
    }
    let Some((body, mime, etag)) = state.assets.read(&file).await else {
        return (
            StatusCode::NOT_FOUND,
            format!("no file `/{file}` in the dashboard"),
        )
            .into_response();
    };
    let mut response = Response::new(body);
    if let Some(etag) = etag {
        if headers
            .get(header::IF_NONE_MATCH)
            .is_some_and(|sent| sent.as_bytes() == etag.as_bytes())
        {
            let mut not_modified = StatusCode::NOT_MODIFIED.into_response();
            if let Ok(value) = HeaderValue::from_str(&etag) {
                not_modified.headers_mut().insert(header::ETAG, value);
            }
            return not_modified;
        }
        if let Ok(value) = HeaderValue::from_str(&etag) {
            response.headers_mut().insert(header::ETAG, value);
        }
    }
    let headers = response.headers_mut();
    if let Ok(value) = HeaderValue::from_str(&mime) {
        headers.insert(header::CONTENT_TYPE, value);
    }
    // Revalidated on every load: a new binary or an edited working tree shows at once.
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_paths_map_onto_files_without_leaving_the_folder() {
        assert_eq!(clean("/").as_deref(), Some("index.html"));
        assert_eq!(clean("/js/app.js").as_deref(), Some("js/app.js"));
        assert_eq!(clean("/vendor/").as_deref(), Some("vendor/index.html"));
        assert_eq!(clean("/../Cargo.toml"), None);
        assert_eq!(clean("/js/../../x"), None);
        assert_eq!(clean("/.git/config"), None);
        assert_eq!(clean("/js//app.js"), None);
        assert_eq!(clean("/js\\..\\x"), None);
    }

    #[test]
    fn the_binary_embeds_every_required_file() {
        assert_eq!(Assets::embedded().missing(), Vec::<&str>::new());
    }

    #[test]
    fn a_folder_without_uplot_is_missing_it() {
        let folder = tempfile::tempdir().unwrap();
        std::fs::write(folder.path().join("index.html"), "<!doctype html>").unwrap();
        let assets = Assets {
            root: Some(folder.path().to_path_buf()),
            vendor: None,
        };
        let missing = assets.missing();
        assert!(
            missing.contains(&"vendor/uplot/uPlot.iife.min.js"),
            "{missing:?}"
        );
        assert!(!missing.contains(&"index.html"), "{missing:?}");
    }
}
