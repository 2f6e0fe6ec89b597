//! The dashboard carried by the binary: uPlot vendored at the version of package-lock.json
//! and identical to the npm package, the page and uPlot served from an empty working
//! folder, `--static DIR` for a working tree, and a page in words when files are missing.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

use reqwest::StatusCode;
use serde_json::Value;

use crate::helpers::spawn_app_with;

fn repo(path: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

#[test]
fn vendored_uplot_is_the_version_of_the_lock_file_and_byte_identical_to_the_npm_package() {
    let lock: Value =
        serde_json::from_str(&std::fs::read_to_string(repo("package-lock.json")).unwrap()).unwrap();
    let version = lock["packages"]["node_modules/uplot"]["version"]
        .as_str()
        .expect("uplot in package-lock.json");
    let readme = std::fs::read_to_string(repo("static/vendor/uplot/README.md")).unwrap();
    assert!(
        readme.starts_with(&format!("uPlot {version} ")),
        "static/vendor/uplot/README.md names another version than {version}"
    );
    let vendored = repo("static/vendor/uplot");
    assert!(
        vendored.join("LICENSE").is_file(),
        "the licence is beside the files"
    );
    let npm = repo("node_modules/uplot");
    if !npm.join("dist").is_dir() {
        eprintln!("node_modules/uplot is not installed: only the version was compared");
        return;
    }
    let package: Value =
        serde_json::from_str(&std::fs::read_to_string(npm.join("package.json")).unwrap()).unwrap();
    assert_eq!(
        package["version"], version,
        "node_modules differs from the lock file"
    );
    let mut compared = 0;
    for entry in std::fs::read_dir(npm.join("dist")).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name();
        let ours = std::fs::read(vendored.join(&name))
            .unwrap_or_else(|e| panic!("static/vendor/uplot/{name:?}: {e}"));
        assert!(
            ours == std::fs::read(entry.path()).unwrap(),
            "static/vendor/uplot/{name:?} differs from node_modules/uplot/dist"
        );
        compared += 1;
    }
    assert_eq!(
        std::fs::read(vendored.join("LICENSE")).unwrap(),
        std::fs::read(npm.join("LICENSE")).unwrap()
    );
    assert!(compared >= 2, "uPlot's dist has its files");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_binary_started_in_an_empty_folder_serves_the_dashboard_and_uplot() {
    let folder = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args([
            "--addr",
            "127.0.0.1:0",
            "serve",
            "--data",
            "data",
            "--grace",
            "0",
        ])
        .current_dir(folder.path())
        .env("BACKSTEP_LOG_FORMAT", "json")
        .env_remove("BACKSTEP_STATIC")
        .env_remove("BACKSTEP_VENDOR")
        .stdout(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut log = Vec::new();
    let addr = loop {
        let line = lines.next().expect("a log line").expect("readable");
        let entry: Value = serde_json::from_str(&line).expect("a JSON log line");
        log.push(entry.clone());
        if let Some(addr) = entry["fields"]["addr"].as_str() {
            break addr.to_string();
        }
    };
    std::thread::spawn(move || for _ in lines {});
    assert!(
        log.iter()
            .any(|e| e["fields"]["source"] == "embedded in the binary"),
        "the start says where the dashboard comes from: {log:?}"
    );
    let client = reqwest::Client::new();
    let page = client.get(format!("http://{addr}/")).send().await.unwrap();
    assert_eq!(page.status(), StatusCode::OK);
    let html = page.text().await.unwrap();
    assert!(html.contains("/vendor/uplot/uPlot.iife.min.js"), "{html}");
    for (path, file) in [
        (
            "/vendor/uplot/uPlot.iife.min.js",
            "static/vendor/uplot/uPlot.iife.min.js",
        ),
        (
            "/vendor/uplot/uPlot.min.css",
            "static/vendor/uplot/uPlot.min.css",
        ),
        ("/js/app.js", "static/js/app.js"),
    ] {
        let response = client
            .get(format!("http://{addr}{path}"))
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{path}");
        let body = response.bytes().await.unwrap();
        assert!(
            body == std::fs::read(repo(file)).unwrap(),
            "{path} is not {file}"
        );
    }
    let missing = client
        .get(format!("http://{addr}/no-such-file.js"))
        .send()
        .await
        .unwrap();
    assert_eq!(missing.status(), StatusCode::NOT_FOUND);
    // Nothing was written beside the binary but the data folder it was given.
    let written: Vec<_> = std::fs::read_dir(folder.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(written, vec![std::ffi::OsString::from("data")]);
    child.kill().unwrap();
    child.wait().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_embedded_file_is_revalidated_by_its_etag() {
    let app = spawn_app_with(None, |_| {}).await;
    let first = app.client.get(app.url("/app.css")).send().await.unwrap();
    assert_eq!(first.status(), StatusCode::OK);
    let etag = first.headers()["etag"].to_str().unwrap().to_string();
    let again = app
        .client
        .get(app.url("/app.css"))
        .header("if-none-match", &etag)
        .send()
        .await
        .unwrap();
    assert_eq!(again.status(), StatusCode::NOT_MODIFIED);
    let other = app.client.get(app.url("/js/app.js")).send().await.unwrap();
    assert_ne!(other.headers()["etag"].to_str().unwrap(), etag);
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn static_dir_serves_a_working_tree_and_says_in_words_what_it_lacks() {
    let tree = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tree.path().join("js")).unwrap();
    std::fs::write(tree.path().join("index.html"), "<p>edited</p>").unwrap();
    std::fs::write(tree.path().join("app.css"), "body{}").unwrap();
    std::fs::write(tree.path().join("js/app.js"), "// edited").unwrap();
    let root = tree.path().to_path_buf();
    let app = spawn_app_with(None, move |config| config.assets.root = Some(root)).await;
    let (status, text) = get_text(&app, "/js/app.js").await;
    assert_eq!((status, text.as_str()), (StatusCode::OK, "// edited"));
    // No uPlot in the tree: the page says so, naming the files, instead of failing to draw.
    let (status, page) = get_text(&app, "/").await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE);
    assert!(page.contains("The dashboard cannot start"), "{page}");
    assert!(page.contains("vendor/uplot/uPlot.iife.min.js"), "{page}");
    assert!(
        !page.contains("js/app.js"),
        "present files are not listed: {page}"
    );
    app.shutdown().await;

    // With uPlot from a folder of its own (--vendor) the working tree is complete.
    let vendor = repo("static/vendor/uplot");
    let root = tree.path().to_path_buf();
    let app = spawn_app_with(None, move |config| {
        config.assets.root = Some(root);
        config.assets.vendor = Some(vendor);
    })
    .await;
    let (status, page) = get_text(&app, "/").await;
    assert_eq!((status, page.as_str()), (StatusCode::OK, "<p>edited</p>"));
    let (status, _) = get_text(&app, "/vendor/uplot/uPlot.min.css").await;
    assert_eq!(status, StatusCode::OK);
    app.shutdown().await;
}

async fn get_text(app: &crate::helpers::TestApp, path: &str) -> (StatusCode, String) {
    let response = app.client.get(app.url(path)).send().await.unwrap();
    (response.status(), response.text().await.unwrap())
}
