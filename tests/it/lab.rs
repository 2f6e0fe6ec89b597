//! The lab on a real server (SPEC 6.6): the shipped exercises' goals graded by the server
//! (each solution passes, each preset as given does not), exercise locks through every
//! kind of job, what a job changed against its preset, and the instructor's class table.

use std::path::{Path, PathBuf};

use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{spawn_app_with, TestApp};

const ADMIN: &str = "admin-token-for-the-lab-tests-01";

/// The exercises shipped in the repository's `presets/` folder.
fn shipped() -> (PathBuf, Vec<(String, Value)>) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("presets");
    let mut exercises: Vec<(String, Value)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "json"))
        .map(|path| {
            let name = path.file_stem().unwrap().to_str().unwrap().to_string();
            let text = std::fs::read_to_string(&path).unwrap();
            (name, serde_json::from_str(&text).unwrap())
        })
        .collect();
    exercises.sort_by(|a, b| a.0.cmp(&b.0));
    (dir, exercises)
}

async fn call(
    app: &TestApp,
    method: reqwest::Method,
    path: &str,
    token: Option<&str>,
    body: Option<&Value>,
) -> (StatusCode, Value) {
    let mut request = app.client.request(method, app.url(path));
    if let Some(token) = token {
        request = request.bearer_auth(token);
    }
    if let Some(body) = body {
        request = request.json(body);
    }
    let response = request.send().await.unwrap();
    let status = response.status();
    let text = response.text().await.unwrap();
    (status, serde_json::from_str(&text).unwrap_or(Value::Null))
}

async fn finished_as(app: &TestApp, token: Option<&str>, body: &Value) -> Value {
    let (status, job) = call(app, reqwest::Method::POST, "/api/jobs", token, Some(body)).await;
    assert_eq!(status, StatusCode::ACCEPTED, "{body}: {job}");
    let id = job["id"].as_str().unwrap().to_string();
    for _ in 0..6000 {
        let (_, job) = call(
            app,
            reqwest::Method::GET,
            &format!("/api/jobs/{id}"),
            token,
            None,
        )
        .await;
        if !["queued", "running", "interrupted"].contains(&job["status"].as_str().unwrap_or("")) {
            return job;
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    panic!("job {id} did not finish");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_shipped_exercise_has_a_solution_that_passes_and_its_preset_does_not() {
    let (dir, exercises) = shipped();
    assert!(!exercises.is_empty(), "presets/ ships exercises");
    let app = spawn_app_with(None, |config| config.presets_dir = Some(dir)).await;
    for (name, file) in &exercises {
        let goal = &file["goal"];
        assert!(goal.is_object(), "{name} has a goal");
        let solution = file["solution"].clone();
        assert!(solution.is_object(), "{name} has a solution");

        let given = finished_as(&app, None, &json!({"preset": name})).await;
        assert_eq!(given["goal"]["graded"], true, "{name}: {}", given["goal"]);
        assert_eq!(
            given["goal"]["passed"], false,
            "{name}: the preset as given does not pass: {}",
            given["goal"]
        );
        let solved = finished_as(&app, None, &json!({"preset": name, "overrides": solution})).await;
        let grade = &solved["goal"];
        assert_eq!(
            grade["passed"], true,
            "{name}: its solution passes: {grade}"
        );
        let checks = grade["checks"].as_array().unwrap();
        assert_eq!(checks.len(), goal["checks"].as_array().unwrap().len());
        for (check, asked) in checks.iter().zip(goal["checks"].as_array().unwrap()) {
            assert_eq!(check["metric"], asked["metric"]);
            assert_eq!(check["ok"], true, "{check}");
            // The value is the job's own statistic, read back from its statistics.
            let metric = asked["metric"].as_str().unwrap();
            let stat = check["stat"].as_str().unwrap();
            let base = &solved["statistics"]["variants"]["base"][metric];
            assert_eq!(check["value"], base[stat], "{metric}.{stat}");
            if let Some(below) = asked["below"].as_f64() {
                assert!(check["value"].as_f64().unwrap() < below);
            }
        }
        // What the solution changed, against the exercise.
        assert_eq!(solved["changes_against"], name.as_str());
        assert!(
            !solved["changes"].as_array().unwrap().is_empty(),
            "{}",
            solved["changes"]
        );
        assert_eq!(given["changes"], json!([]));
        // The goal is beside the task in the presets list.
        let (_, detail) = app.get(&format!("/api/presets/{name}")).await;
        assert!(
            backstep::lab::same(&detail["exercise"]["goal"]["checks"], &goal["checks"]),
            "{}",
            detail["exercise"]
        );
        // A run smaller than the goal asks is not graded, and says why.
        let runs = goal["runs"].as_u64().unwrap_or(1);
        if runs > 1 {
            let single = finished_as(
                &app,
                None,
                &json!({"preset": name, "overrides": {"ensemble": null}}),
            )
            .await;
            assert_eq!(single["goal"]["graded"], false, "{}", single["goal"]);
            assert!(single["goal"]["reason"]
                .as_str()
                .unwrap()
                .contains(&format!("at least {runs}")));
        }
    }
}

fn locked_exercise() -> Value {
    json!({"title": "Locks", "task": "Keep kb and t_end.", "preset": "example1",
           "overrides": {"sim": {"t_end": 20, "dt": 0.01, "control_dt": 0.01, "sample_dt": 0.01}},
           "locked": ["controller.kb", "sim.t_end"]})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn exercise_locks_hold_for_every_kind_of_job() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("locks.json"), locked_exercise().to_string()).unwrap();
    let folder = dir.path().to_path_buf();
    let app = spawn_app_with(None, |config| config.presets_dir = Some(folder)).await;
    let ensemble = json!({"runs": 2});
    let tune = |path: &str| {
        json!({"parameters": [{"path": path, "lo": 1.0, "hi": 6.0}],
                                   "minimize": "output_index", "budget": 2})
    };
    // (overrides, the path the 422 names, or None: accepted)
    let cases: Vec<(&str, Value, Option<&str>)> = vec![
        (
            "direct",
            json!({"controller": {"kb": [1.0, 1.74]}}),
            Some("controller.kb"),
        ),
        ("direct, as a float", json!({"sim": {"t_end": 20.0}}), None),
        (
            "direct, unchanged as written",
            json!({"controller": {"kb": [1.1, 1.74]}}),
            None,
        ),
        (
            "compare variant",
            json!({"compare": [{"name": "wider", "overrides": {"controller": {"kb": [1.3, 1.74]}}}]}),
            Some("compare[0].overrides.controller.kb"),
        ),
        (
            "compare variant, the second",
            json!({"compare": [
            {"name": "ok", "overrides": {"controller": {"lambda": [7.0, 4.0]}}},
            {"name": "longer", "overrides": {"sim": {"t_end": 30}}}]}),
            Some("compare[1].overrides.sim.t_end"),
        ),
        (
            "compare variant, same value as a float",
            json!({"compare": [{"name": "same", "overrides": {"sim": {"t_end": 20.0}}}]}),
            None,
        ),
        (
            "compare variant of a free field",
            json!({"compare": [{"name": "l7", "overrides": {"controller": {"lambda": [7.0, 4.0]}}}]}),
            None,
        ),
        (
            "sweep axis on an element",
            json!({"sweep": {"axes": [{"path": "controller.kb.0", "values": [1.0, 1.2]}]}}),
            Some("sweep.axes[0].path"),
        ),
        (
            "sweep axis on the whole array",
            json!({"sweep": {"axes": [{"path": "controller.kb", "values": [[1.0, 1.74], [1.2, 1.74]]}]}}),
            Some("sweep.axes[0].path"),
        ),
        (
            "sweep axis, the second",
            json!({"sweep": {"axes": [
            {"path": "controller.lambda.0", "values": [6.0, 7.0]},
            {"path": "sim.t_end", "values": [10.0, 20.0]}]}}),
            Some("sweep.axes[1].path"),
        ),
        (
            "sweep of a free field",
            json!({"sweep": {"axes": [{"path": "controller.lambda.0", "values": [6.0, 7.0]}]}}),
            None,
        ),
        (
            "tune parameter",
            json!({"ensemble": ensemble, "tune": tune("controller.kb.1")}),
            Some("tune.parameters[0].path"),
        ),
        (
            "tune of a free field",
            json!({"ensemble": ensemble, "tune": tune("controller.lambda.1")}),
            None,
        ),
    ];
    for (what, overrides, refused) in cases {
        let body = json!({"preset": "locks", "overrides": overrides});
        let (status, answer) = call(
            &app,
            reqwest::Method::POST,
            "/api/validate",
            None,
            Some(&body),
        )
        .await;
        match refused {
            Some(path) => {
                assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{what}: {answer}");
                let details = answer["error"]["details"].as_array().unwrap();
                assert_eq!(details.len(), 1, "{what}: {answer}");
                assert_eq!(details[0]["path"], path, "{what}: {answer}");
                let reason = details[0]["reason"].as_str().unwrap();
                assert!(
                    reason.contains("locked by the exercise `locks`"),
                    "{what}: {reason}"
                );
                // The body names which locked field it touches.
                let locked = if body.to_string().contains("t_end") {
                    "`sim.t_end`"
                } else {
                    "`controller.kb`"
                };
                assert!(
                    reason.contains(locked),
                    "{what}: the reason names the locked path: {reason}"
                );
                // The same body is refused as a job, and nothing is stored.
                let (status, _) =
                    call(&app, reqwest::Method::POST, "/api/jobs", None, Some(&body)).await;
                assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{what}");
            }
            None => assert_eq!(status, StatusCode::OK, "{what}: {answer}"),
        }
    }
    let (_, list) = app.get("/api/jobs").await;
    assert_eq!(list["total"], 0, "no refused job was stored");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_names_what_it_changed_against_its_preset() {
    let app = spawn_app_with(None, |_| {}).await;
    let short = json!({"sim": {"t_end": 1.0}, "controller": {"lambda": [12, 4.0]}});
    let job = finished_as(
        &app,
        None,
        &json!({"preset": "example1", "overrides": short}),
    )
    .await;
    assert_eq!(job["changes_against"], "example1");
    assert_eq!(
        job["changes"],
        json!([{"path": "controller.lambda[0]", "from": 6.0, "to": 12.0},
               {"path": "sim.t_end", "from": 50.0, "to": 1.0}])
    );
    // A full spec is compared with the built-in preset it is closest to.
    let (_, preset) = app.get("/api/presets/example2").await;
    let mut spec = preset["spec"].clone();
    spec["sim"]["t_end"] = json!(1.0);
    let full = finished_as(&app, None, &spec).await;
    assert_eq!(full["preset"], Value::Null);
    assert_eq!(full["changes_against"], "example2");
    assert_eq!(
        full["changes"],
        json!([{"path": "sim.t_end", "from": preset["spec"]["sim"]["t_end"], "to": 1.0}])
    );
    // Listings carry them too, though they leave out the spec.
    let (_, list) = app.get("/api/jobs").await;
    let listed = &list["jobs"][1];
    assert!(listed.get("spec").is_none());
    assert_eq!(listed["changes"], job["changes"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_class_table_shows_every_student_to_its_instructor_and_no_one_else() {
    let (dir, exercises) = shipped();
    let (name, file) = exercises[0].clone();
    let app = spawn_app_with(None, |config| {
        config.admin_token = Some(ADMIN.to_string());
        config.presets_dir = Some(dir);
    })
    .await;
    let create = |name: &str, students: u32| json!({"name": name, "students": students});
    let (status, created) = call(
        &app,
        reqwest::Method::POST,
        "/api/workspaces",
        Some(ADMIN),
        Some(&create("lab", 3)),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    let (_, other) = call(
        &app,
        reqwest::Method::POST,
        "/api/workspaces",
        Some(ADMIN),
        Some(&create("other", 1)),
    )
    .await;
    let id = created["id"].as_str().unwrap().to_string();
    let instructor = created["instructor_token"].as_str().unwrap().to_string();
    let students: Vec<String> = created["student_tokens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap().to_string())
        .collect();

    let solved = finished_as(
        &app,
        Some(&students[0]),
        &json!({"preset": name, "overrides": file["solution"]}),
    )
    .await;
    finished_as(&app, Some(&students[0]), &json!({"preset": name})).await;
    finished_as(&app, Some(&students[1]), &json!({"preset": name})).await;

    let path = format!("/api/workspaces/{id}/class");
    for token in [ADMIN, instructor.as_str()] {
        let (status, class) = call(&app, reqwest::Method::GET, &path, Some(token), None).await;
        assert_eq!(status, StatusCode::OK, "{class}");
        let rows = class["students"].as_array().unwrap();
        let members: Vec<&str> = rows.iter().map(|r| r["member"].as_str().unwrap()).collect();
        assert_eq!(members, ["student-01", "student-02", "student-03"]);
        assert_eq!(rows[0]["runs"], 2);
        assert_eq!(rows[0]["exercises"][&name]["passed"], true, "{class}");
        assert_eq!(rows[0]["exercises"][&name]["graded"], 2);
        assert_eq!(
            rows[0]["exercises"][&name]["best"]["job"], solved["id"],
            "the passing run is the best"
        );
        assert_eq!(rows[1]["runs"], 1);
        assert_eq!(rows[1]["exercises"][&name]["passed"], false);
        assert_eq!(
            rows[1]["exercises"][&name]["best"]["grade"]["passed"],
            false
        );
        assert_eq!(
            rows[2]["runs"], 0,
            "a student who has not started is listed"
        );
        assert_eq!(rows[2]["last_active"], Value::Null);
        assert_eq!(rows[2]["exercises"][&name]["best"], Value::Null);
        assert!(rows[0]["last_active"].as_str().unwrap() >= solved["created_at"].as_str().unwrap());
    }
    // A student, and another workspace's instructor: as if the workspace did not exist.
    let stranger = other["instructor_token"].as_str().unwrap();
    for token in [students[0].as_str(), stranger] {
        let (status, body) = call(&app, reqwest::Method::GET, &path, Some(token), None).await;
        assert_eq!(status, StatusCode::NOT_FOUND, "{body}");
        let replace = format!("/api/workspaces/{id}/members/student-02/token");
        let (status, _) = call(&app, reqwest::Method::POST, &replace, Some(token), None).await;
        assert_eq!(status, StatusCode::NOT_FOUND);
    }
    let (status, _) = call(&app, reqwest::Method::GET, &path, None, None).await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);

    // The instructor revokes a student's token: the old one stops, the new one works.
    let replace = format!("/api/workspaces/{id}/members/student-02/token");
    let (status, fresh) = call(
        &app,
        reqwest::Method::POST,
        &replace,
        Some(&instructor),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{fresh}");
    assert_eq!(fresh["member"], "student-02");
    let (status, _) = call(
        &app,
        reqwest::Method::GET,
        "/api/jobs",
        Some(&students[1]),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
    let (status, list) = call(
        &app,
        reqwest::Method::GET,
        "/api/jobs",
        Some(fresh["token"].as_str().unwrap()),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(list["total"], 1, "the member keeps its jobs");
    let missing = format!("/api/workspaces/{id}/members/student-09/token");
    let (status, _) = call(
        &app,
        reqwest::Method::POST,
        &missing,
        Some(&instructor),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND);
}

fn write(dir: &std::path::Path, name: &str, value: &Value) {
    std::fs::write(dir.join(name), value.to_string()).unwrap();
}

#[test]
fn numbers_are_equal_as_numbers_and_changes_name_the_element() {
    assert!(backstep::lab::same(&json!(20), &json!(20.0)));
    assert!(backstep::lab::same(
        &json!({"a": [1, 2.5]}),
        &json!({"a": [1.0, 2.5]})
    ));
    assert!(!backstep::lab::same(&json!(20), &json!(20.5)));
    let from =
        json!({"controller": {"lambda": [6.0, 4.0], "kb": [1.1, 1.74]}, "sim": {"t_end": 20}});
    let to =
        json!({"controller": {"lambda": [12, 4.0], "kb": [1.1, 1.74]}, "sim": {"t_end": 20.0}});
    assert_eq!(
        backstep::lab::changes(&from, &to),
        vec![backstep::lab::Change {
            path: "controller.lambda[0]".into(),
            from: Some(json!(6.0)),
            to: Some(json!(12))
        }]
    );
    let grown =
        json!({"controller": {"lambda": [6.0, 4.0, 1.0], "kb": [1.1, 1.74]}, "sim": {"t_end": 20}});
    assert_eq!(
        backstep::lab::changes(&from, &grown)[0].path,
        "controller.lambda"
    );
}

#[test]
fn goals_refuse_unknown_metrics_and_missing_bounds() {
    let goal: backstep::lab::Goal =
        serde_json::from_value(json!({"checks": [{"metric": "output_index", "below": 2}]}))
            .unwrap();
    assert_eq!(goal.runs, 1);
    assert!(goal.check().is_ok());
    for (bad, says) in [
        (
            json!({"checks": [{"metric": "speed", "below": 2}]}),
            "unknown metric `speed`",
        ),
        (
            json!({"checks": [{"metric": "output_index"}]}),
            "give `below` or `above`",
        ),
        (
            json!({"checks": [{"metric": "output_index", "stat": "median", "below": 1}]}),
            "`median` is not one of",
        ),
        (
            json!({"checks": [{"metric": "p_barrier_crossed", "stat": "mean", "below": 1}]}),
            "`mean` is not one of p",
        ),
        (
            json!({"runs": 0, "checks": [{"metric": "iae", "below": 1}]}),
            "`goal.runs`",
        ),
        (json!({"checks": []}), "`goal.checks`"),
    ] {
        let goal: backstep::lab::Goal = serde_json::from_value(bad.clone()).unwrap();
        let error = goal.check().unwrap_err();
        assert!(error.contains(says), "{bad}: {error}");
    }
}
#[cfg(unix)]
#[test]
fn only_regular_files_are_read_and_a_fifo_or_a_device_is_refused_at_once() {
    type Make = fn(&Path);
    let cases: [(&str, Make); 3] = [
        ("not a regular file", |file| {
            let made = std::process::Command::new("mkfifo")
                .arg(file)
                .status()
                .unwrap();
            assert!(made.success());
        }),
        ("not a regular file", |file| {
            std::os::unix::fs::symlink("/dev/zero", file).unwrap();
        }),
        ("a folder", |file| std::fs::create_dir(file).unwrap()),
    ];
    for (expected, make) in cases {
        let dir = tempfile::tempdir().unwrap();
        make(&dir.path().join("lab.json"));
        // A FIFO would block the open until a writer came; /dev/zero never ends.
        let error =
            backstep::presets::LabPresets::load(dir.path(), &backstep::sim::Limits::default())
                .unwrap_err();
        assert!(error.contains("lab.json: "), "{error}");
        assert!(error.contains(expected), "{error}");
    }
    // A symbolic link to a regular exercise file is read.
    let dir = tempfile::tempdir().unwrap();
    let real = tempfile::tempdir().unwrap();
    write(
        real.path(),
        "lab.json",
        &json!({"title": "t", "task": "x", "preset": "example1"}),
    );
    std::os::unix::fs::symlink(real.path().join("lab.json"), dir.path().join("lab.json")).unwrap();
    assert!(
        backstep::presets::LabPresets::load(dir.path(), &backstep::sim::Limits::default()).is_ok()
    );
    // Past the cap.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("big.json"), vec![b' '; 300 * 1024]).unwrap();
    let error = backstep::presets::LabPresets::load(dir.path(), &backstep::sim::Limits::default())
        .unwrap_err();
    assert!(
        error.contains("big.json: 307200 bytes, at most 256 KiB"),
        "{error}"
    );
}

#[test]
fn a_goal_and_a_solution_are_checked_at_start() {
    let base =
        json!({"title": "t", "task": "x", "preset": "example1", "locked": ["controller.kb"]});
    let with = |key: &str, value: Value| {
        let mut file = base.clone();
        file[key] = value;
        file
    };
    for (file, expected) in [
        (
            with("goal", json!({"checks": [{"metric": "nope", "below": 1}]})),
            "`goal.checks[0].metric`: unknown metric `nope`",
        ),
        (
            with(
                "goal",
                json!({"checks": [{"metric": "iae", "below": 1, "colour": 2}]}),
            ),
            "`goal.checks[0]",
        ),
        (
            with("solution", json!({"controller": {"kb": [1.0, 1.74]}})),
            "`solution`: controller.kb: locked",
        ),
        (
            with("solution", json!({"controller": {"lambda": [-1.0, 4.0]}})),
            "`solution`: controller.lambda[0]",
        ),
        (with("solution", json!(3)), "`solution`: must be an object"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "lab.json", &file);
        let error =
            backstep::presets::LabPresets::load(dir.path(), &backstep::sim::Limits::default())
                .unwrap_err();
        assert!(error.contains(expected), "{file}: {error}");
    }
    let dir = tempfile::tempdir().unwrap();
    let mut file = with(
        "goal",
        json!({"runs": 1, "checks": [{"metric": "iae", "below": 1}]}),
    );
    file["solution"] = json!({"controller": {"lambda": [12, 4]}});
    write(dir.path(), "lab.json", &file);
    let presets =
        backstep::presets::LabPresets::load(dir.path(), &backstep::sim::Limits::default()).unwrap();
    let lab = presets.get("lab").unwrap();
    assert_eq!(lab.goal.as_ref().unwrap().checks[0].metric, "iae");
    assert_eq!(
        lab.solution,
        Some(json!({"controller": {"lambda": [12, 4]}}))
    );
}

/// A workspace offers the exercises it was made with (SPEC 6.6): its students list, read and
/// submit only those, its class table grades only those, another workspace made without a
/// list offers every exercise, and a name that is no exercise is refused naming its index.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_workspace_offers_only_the_exercises_it_was_made_with() {
    let dir = tempfile::tempdir().unwrap();
    let (shipped_dir, exercises) = shipped();
    let (lab1, file) = exercises[0].clone();
    std::fs::copy(
        shipped_dir.join(format!("{lab1}.json")),
        dir.path().join(format!("{lab1}.json")),
    )
    .unwrap();
    let mut second = file.clone();
    second["title"] = json!("The same task, a second time");
    std::fs::write(dir.path().join("again.json"), second.to_string()).unwrap();
    let folder = dir.path().to_path_buf();
    let app = spawn_app_with(None, |config| {
        config.admin_token = Some(ADMIN.to_string());
        config.presets_dir = Some(folder);
    })
    .await;
    let post = |body: Value| {
        let app = &app;
        async move {
            call(
                app,
                reqwest::Method::POST,
                "/api/workspaces",
                Some(ADMIN),
                Some(&body),
            )
            .await
        }
    };
    // Names that are not exercises, or listed twice, are refused with their index.
    for (exercises, path) in [
        (json!([lab1, "example1"]), "exercises[1]"),
        (json!(["again", "nope"]), "exercises[1]"),
        (json!(["again", "again"]), "exercises[1]"),
    ] {
        let (status, body) =
            post(json!({"name": "bad", "students": 1, "exercises": exercises})).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
        assert_eq!(body["error"]["details"][0]["path"], path, "{body}");
    }
    let (status, only) =
        post(json!({"name": "only-again", "students": 1, "exercises": ["again"]})).await;
    assert_eq!(status, StatusCode::CREATED, "{only}");
    assert_eq!(only["exercises"], json!(["again"]));
    let (_, every) = post(json!({"name": "every", "students": 1})).await;
    assert_eq!(every["exercises"], Value::Null);

    let names = |list: &Value| -> Vec<String> {
        list["presets"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| !p["exercise"].is_null())
            .map(|p| p["name"].as_str().unwrap().to_string())
            .collect()
    };
    let student = only["student_tokens"][0].as_str().unwrap().to_string();
    let (_, list) = call(
        &app,
        reqwest::Method::GET,
        "/api/presets",
        Some(&student),
        None,
    )
    .await;
    assert_eq!(names(&list), vec!["again".to_string()], "{list}");
    assert!(
        list["presets"]
            .as_array()
            .unwrap()
            .iter()
            .any(|p| p["name"] == "example1"),
        "the paper's presets stay: {list}"
    );
    let (status, _) = call(
        &app,
        reqwest::Method::GET,
        &format!("/api/presets/{lab1}"),
        Some(&student),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let (status, refused) = call(
        &app,
        reqwest::Method::POST,
        "/api/jobs",
        Some(&student),
        Some(&json!({"preset": lab1})),
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{refused}");
    assert_eq!(
        refused["error"]["details"][0]["path"], "preset",
        "{refused}"
    );
    // The offered exercise runs, and the class table grades it alone.
    let solution = file["solution"].clone();
    let job = finished_as(
        &app,
        Some(&student),
        &json!({"preset": "again", "overrides": solution}),
    )
    .await;
    assert_eq!(job["goal"]["passed"], true, "{job}");
    let instructor = only["instructor_token"].as_str().unwrap().to_string();
    let (status, class) = call(
        &app,
        reqwest::Method::GET,
        &format!("/api/workspaces/{}/class", only["id"].as_str().unwrap()),
        Some(&instructor),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{class}");
    let graded: Vec<&String> = class["students"][0]["exercises"]
        .as_object()
        .unwrap()
        .keys()
        .collect();
    assert_eq!(graded, vec!["again"], "{class}");
    assert_eq!(
        class["students"][0]["exercises"]["again"]["passed"], true,
        "{class}"
    );

    // A workspace made without a list offers every exercise.
    let anyone = every["student_tokens"][0].as_str().unwrap().to_string();
    let (_, list) = call(
        &app,
        reqwest::Method::GET,
        "/api/presets",
        Some(&anyone),
        None,
    )
    .await;
    let mut all = names(&list);
    all.sort();
    let mut expected = vec!["again".to_string(), lab1.clone()];
    expected.sort();
    assert_eq!(all, expected, "{list}");
}
