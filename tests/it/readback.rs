//! Every accepted job reads back as the list says (issue 21, point 6): results with
//! invalid tuning candidates, integer tuning parameters and non-finite statistics are
//! stored and read again on both backends, never answered as damaged rows.

use serde_json::{json, Value};

use crate::helpers::{example1, spawn_app_with};
use crate::on_both_backends;

/// Submits `body`, waits for its end, and answers it as GET and as the list show it.
async fn run_and_read(app: &crate::helpers::TestApp, body: &Value) -> (Value, Value) {
    let job = app.submit(body).await;
    let id = job["id"].as_str().unwrap().to_string();
    app.wait_finished(&id).await;
    // Past the end the job has left memory: both answers come from the store.
    let got = app.wait_until(&id, |job| job["status"] != "running").await;
    let (_, list) = app.get("/api/jobs?limit=100").await;
    let listed = list["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|job| job["id"] == id.as_str())
        .cloned()
        .expect("the job is listed");
    (got, listed)
}

fn assert_reads_back(got: &Value, listed: &Value) {
    let error = got["error"].as_str().unwrap_or_default();
    assert!(!error.contains("damaged row"), "{got}");
    assert_eq!(got["status"], listed["status"], "GET {got}\nlist {listed}");
    assert_eq!(got["status"], "completed", "{got}");
}

on_both_backends! {
    async fn a_tune_that_met_invalid_candidates_reads_back(backend) {
        let app = spawn_app_with(None, |config| backend.configure(config)).await;
        // beta in [0.01, 1] meets candidates the validation refuses.
        let body = example1(json!({
            "sim": {"t_end": 0.2},
            "ensemble": {"runs": 1, "seed": 1},
            "tune": {"parameters": [{"path": "controller.beta", "lo": 0.01, "hi": 1.0}],
                     "minimize": "output_index", "budget": 6, "seed": 5}
        }));
        let (got, listed) = run_and_read(&app, &body).await;
        assert_reads_back(&got, &listed);
        let evaluations = got["tune"]["evaluations"].as_array().expect("evaluations");
        assert!(!evaluations.is_empty(), "{got}");
        app.shutdown().await;
    }
}

on_both_backends! {
    async fn a_tune_of_an_integer_parameter_reads_back_with_integers(backend) {
        let app = spawn_app_with(None, |config| backend.configure(config)).await;
        let body = example1(json!({
            "sim": {"t_end": 0.2},
            "ensemble": {"runs": 1, "seed": 1},
            "tune": {"parameters": [{"path": "controller.networks.0.grid.per_axis", "lo": 3, "hi": 9}],
                     "minimize": "output_index", "budget": 5, "seed": 7}
        }));
        let (got, listed) = run_and_read(&app, &body).await;
        assert_reads_back(&got, &listed);
        let tune = &got["tune"];
        for evaluation in tune["evaluations"].as_array().expect("evaluations") {
            let value = &evaluation["values"]["controller.networks.0.grid.per_axis"];
            let value = value.as_f64().expect("a number");
            assert!(value.fract() == 0.0, "an integer parameter stays an integer: {evaluation}");
            assert!((3.0..=9.0).contains(&value), "{evaluation}");
        }
        app.shutdown().await;
    }
}

on_both_backends! {
    async fn an_ensemble_with_non_finite_statistics_reads_back(backend) {
        let app = spawn_app_with(None, |config| backend.configure(config)).await;
        let body = example1(json!({
            "sim": {"t_end": 0.2},
            "noise": {"intensity": 1e200},
            "ensemble": {"runs": 3, "seed": 2}
        }));
        let (got, listed) = run_and_read(&app, &body).await;
        let error = got["error"].as_str().unwrap_or_default();
        assert!(!error.contains("damaged row"), "{got}");
        assert_eq!(got["status"], listed["status"], "GET {got}\nlist {listed}");
        assert!(got["statistics"].is_object(), "{got}");
        app.shutdown().await;
    }
}

/// Results with arbitrary numbers in them (any f64: NaN, ±inf, subnormals, the extremes)
/// written by the store read back as they were written, as the answer shows them (JSON,
/// where a non-finite number is `null`), on GET and in listings; never a damaged row.
mod round_trip {
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;

    use backstep::jobs::store::{Database, Finish, Lease, Store};
    use backstep::jobs::{JobRecord, JobStatus};
    use backstep::sim::{self, Limits, Summary};
    use backstep::study::design::Design;
    use backstep::study::statistics::Channels;
    use backstep::study::Statistics;
    use proptest::prelude::*;
    use serde_json::json;

    /// A real result of each kind: a run's summary, an ensemble's statistics, a tuning
    /// run's design (with an invalid candidate).
    fn results() -> (Arc<sim::SpecInput>, Summary, Statistics, Design) {
        let limits = Limits::default();
        let prepare = |overrides: serde_json::Value| {
            sim::prepare(
                &json!({"preset": "example1", "overrides": overrides}),
                &limits,
            )
            .unwrap()
            .0
        };
        let single = prepare(json!({"sim": {"t_end": 0.05}}));
        let summary = sim::simulate(&single, &mut ()).summary;
        let cancel = AtomicBool::new(false);
        let ensemble = prepare(
            json!({"sim": {"t_end": 0.05}, "ensemble": {"runs": 3, "seed": 1},
                                      "compare": [{"name": "other", "overrides": {"controller": {"beta": 0.9}}}]}),
        );
        let statistics = backstep::study::sweep::run_point(&ensemble, 1, &cancel).unwrap();
        let tune = prepare(
            json!({"sim": {"t_end": 0.05}, "ensemble": {"runs": 1, "seed": 1},
            "tune": {"parameters": [{"path": "controller.beta", "lo": 0.01, "hi": 1.0}],
                     "minimize": "output_index", "budget": 3}}),
        );
        let report = backstep::study::tune::run_tune(&tune, &limits, 1, &(), &cancel);
        (
            Arc::new(single.input.clone()),
            summary,
            statistics,
            Design::Tune(report.tune),
        )
    }

    /// Takes the next arbitrary number, round and round.
    struct Numbers<'a>(&'a [f64], usize);

    impl Numbers<'_> {
        fn next(&mut self) -> f64 {
            self.1 += 1;
            self.0[self.1 % self.0.len()]
        }
    }

    /// Puts arbitrary numbers into every number field of the results.
    fn perturb(
        numbers: &mut Numbers,
        summary: &mut Summary,
        statistics: &mut Statistics,
        design: &mut Design,
    ) {
        summary.output_index = numbers.next();
        summary.control_effort_index = numbers.next();
        summary.ise = numbers.next();
        summary.iae = numbers.next();
        summary.max_blf = numbers.next();
        summary.wall_ms = numbers.next();
        for value in summary
            .max_abs_z
            .iter_mut()
            .chain(&mut summary.min_barrier_margin)
        {
            *value = numbers.next();
        }
        summary.settling_time = Some(numbers.next());
        for variant in statistics.variants.values_mut() {
            for channels in variant.metrics.values_mut() {
                let metrics = match channels {
                    Channels::Scalar(metric) => std::slice::from_mut(metric),
                    Channels::PerChannel(metrics) => metrics.as_mut_slice(),
                };
                for metric in metrics {
                    metric.mean = Some(numbers.next());
                    metric.sd = Some(numbers.next());
                    metric.min = Some(numbers.next());
                    metric.ci95 = Some([numbers.next(), numbers.next()]);
                }
            }
            variant.p_completed.ci95 = Some([numbers.next(), numbers.next()]);
            variant.ms_settling_time = Some(numbers.next());
        }
        for difference in &mut statistics.differences {
            for channels in difference.metrics.values_mut() {
                if let Channels::Scalar(metric) = channels {
                    metric.mean = Some(numbers.next());
                    metric.ci95 = Some([numbers.next(), numbers.next()]);
                }
            }
        }
        if let Design::Tune(tune) = design {
            for evaluation in &mut tune.evaluations {
                evaluation.violation = numbers.next();
                evaluation.objective = Some(numbers.next());
                for value in evaluation.values.values_mut() {
                    *value = numbers.next();
                }
            }
        }
    }

    fn shown<T: serde::Serialize>(value: &T) -> serde_json::Value {
        serde_json::to_value(value).unwrap()
    }

    async fn round_trips(store: &Store) {
        let (input, summary, statistics, design) = results();
        let handle = tokio::runtime::Handle::current();
        let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
            cases: 24,
            ..ProptestConfig::default()
        });
        let numbers = proptest::collection::vec(
            prop_oneof![
                4 => proptest::num::f64::ANY,
                1 => Just(f64::NAN),
                1 => Just(f64::INFINITY),
                1 => Just(f64::NEG_INFINITY),
                1 => Just(f64::MAX),
                1 => Just(f64::MIN_POSITIVE / 4.0),
            ],
            1..64,
        );
        runner
            .run(&numbers, |numbers| {
                let (mut summary, mut statistics, mut design) =
                    (summary.clone(), statistics.clone(), design.clone());
                perturb(
                    &mut Numbers(&numbers, 0),
                    &mut summary,
                    &mut statistics,
                    &mut design,
                );
                let record = JobRecord {
                    spec: Some(Arc::clone(&input)),
                    ..JobRecord::new(uuid::Uuid::new_v4(), backstep::jobs::now_ms(), 0.05)
                };
                let finish = Finish {
                    summary: Some(&summary),
                    statistics: Some(&statistics),
                    design: Some(&design),
                    ..Finish::without_result(JobStatus::Completed, Some(1), None, 1)
                };
                let lease = Lease {
                    owner: "test:1".into(),
                    expires: i64::MAX,
                };
                let (got, listed) = tokio::task::block_in_place(|| {
                    handle.block_on(async {
                        store.insert(&record, &lease).await.unwrap();
                        assert!(store
                            .finish_claimed(record.id, &finish, Some(1))
                            .await
                            .unwrap());
                        let got = store.get(record.id).await.unwrap().unwrap();
                        let (page, _) = store
                            .page(&backstep::jobs::owners::Scope::All, 1, None)
                            .await
                            .unwrap();
                        (got, page.into_iter().next().unwrap())
                    })
                });
                prop_assert_eq!(got.status, JobStatus::Completed, "{:?}", got.error);
                prop_assert_eq!(shown(&got.summary), shown(&Some(&summary)));
                prop_assert_eq!(shown(&got.statistics), shown(&Some(&statistics)));
                prop_assert_eq!(shown(&got.design), shown(&Some(&design)));
                prop_assert_eq!(listed.id, record.id);
                prop_assert_eq!(listed.status, JobStatus::Completed, "{:?}", listed.error);
                let mut without_bands = statistics.clone();
                without_bands.bands = None;
                prop_assert_eq!(shown(&listed.statistics), shown(&Some(&without_bands)));
                Ok(())
            })
            .unwrap();
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn sqlite() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).await.unwrap();
        round_trips(&store).await;
        store.close().await;
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn postgres() {
        let Some(crate::helpers::Backend::Postgres(url)) =
            crate::helpers::Backend::postgres().await
        else {
            eprintln!("skipped: BACKSTEP_TEST_POSTGRES is unset");
            return;
        };
        let database = Database::parse(&url).unwrap();
        let store = Store::connect(&database, std::time::Duration::from_secs(10), None)
            .await
            .unwrap();
        round_trips(&store).await;
        store.close().await;
    }
}
