//! Property tests of validation (SPEC 2.7, 5.1): arbitrary JSON documents and structured
//! mutations of the presets go through `prepare`, the function every request and the
//! command line use. Whatever arrives, validation returns (it never panics, and it never
//! allocates what a size field asks for before checking it: an abort would end this test
//! binary), and every rejection names the field it is about.
//!
//! The number of cases of each property is `BACKSTEP_FUZZ_CASES` (default 2000), so that CI
//! spends a bounded few tens of seconds here; a failure prints the shrunk document.

use backstep::sim::{self, presets::PRESETS, Limits, Problem};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use serde_json::{json, Map, Value};

fn cases() -> u32 {
    std::env::var("BACKSTEP_FUZZ_CASES")
        .ok()
        .and_then(|text| text.parse().ok())
        .unwrap_or(2000)
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    })
}

/// Numbers that sit on the edges of what a spec may ask for: sizes near and past every
/// limit, 2^64 - 1, the largest and smallest doubles, negatives and fractions.
fn edge_number() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(json!(0)),
        Just(json!(1)),
        Just(json!(-1)),
        Just(json!(2)),
        Just(json!(7)),
        Just(json!(0.5)),
        Just(json!(1e-300)),
        Just(json!(1e308)),
        Just(json!(-1e308)),
        Just(json!(1000)),
        Just(json!(1_000_001)),
        Just(json!(100_000_000u64)),
        Just(json!(1_000_000_000_000u64)),
        Just(json!(u64::MAX)),
        Just(json!(i64::MIN)),
        Just(json!(4294967296u64)),
        any::<f64>()
            .prop_filter("JSON numbers are finite", |v| v.is_finite())
            .prop_map(|v| json!(v)),
        any::<u32>().prop_map(|v| json!(v)),
    ]
}

/// Words of the spec's vocabulary, so that arbitrary objects reach past the first check.
const WORDS: &[&str] = &[
    "preset",
    "overrides",
    "plant",
    "model",
    "example1",
    "custom",
    "manipulator",
    "drift",
    "diffusion",
    "reference",
    "sines",
    "constraints",
    "kc",
    "controller",
    "beta",
    "lambda",
    "sigma",
    "gamma",
    "kb",
    "theta0",
    "networks",
    "inputs",
    "width",
    "grid",
    "lo",
    "hi",
    "per_axis",
    "centres",
    "actuator",
    "hysteresis",
    "fault",
    "onset",
    "effectiveness",
    "bias",
    "noise",
    "intensity",
    "seed",
    "channels",
    "sim",
    "t_end",
    "dt",
    "sample_dt",
    "control_dt",
    "x0",
    "scheme",
    "rk4",
    "milstein",
    "ensemble",
    "runs",
    "compare",
    "name",
    "convergence",
    "levels",
    "x1",
    "x2",
    "t",
    "yd",
    "theta1",
    "z1",
];

fn text() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(WORDS).prop_map(str::to_string),
        prop::collection::vec(any::<char>(), 0..12).prop_map(|chars| chars.into_iter().collect()),
        // Expressions: operators, functions and numbers in any order.
        prop::collection::vec(
            prop::sample::select(
                &[
                    "x1", "x2", "t", "u", "+", "-", "*", "/", "^", "(", ")", "exp", "sin", "1",
                    "1e-3", "0.5", "max", ",", "sqrt", "1e308", "ln",
                ][..]
            ),
            0..24
        )
        .prop_map(|parts| parts.concat()),
    ]
}

fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        edge_number(),
        text().prop_map(Value::String),
    ];
    leaf.prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::btree_map(text(), inner, 0..6)
                .prop_map(|map| Value::Object(map.into_iter().collect::<Map<_, _>>())),
        ]
    })
}

/// Every JSON pointer in `value`, the root included.
fn pointers(value: &Value, here: String, out: &mut Vec<String>) {
    match value {
        Value::Object(map) => {
            for (key, item) in map {
                pointers(item, format!("{here}/{key}"), out);
            }
        }
        Value::Array(items) => {
            for (index, item) in items.iter().enumerate() {
                pointers(item, format!("{here}/{index}"), out);
            }
        }
        _ => {}
    }
    out.push(here);
}

/// One structured change to a document.
#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the value at the `pick`-th pointer.
    Replace(usize, Value),
    /// Remove the value at the `pick`-th pointer.
    Remove(usize),
    /// Add a key to the `pick`-th pointer, if it is an object.
    Insert(usize, String, Value),
    /// Set a field that sizes an allocation to an edge number.
    Size(&'static str, Value),
}

/// The fields whose values size tables, grids, sample buffers and studies.
const SIZE_FIELDS: &[&str] = &[
    "/controller/networks/0/grid/per_axis",
    "/controller/networks/1/grid/per_axis",
    "/sim/t_end",
    "/sim/dt",
    "/sim/sample_dt",
    "/sim/control_dt",
    "/ensemble/runs",
    "/convergence/levels",
    "/actuator/fault/onset",
];

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), json_value()).prop_map(|(pick, value)| Mutation::Replace(pick, value)),
        any::<usize>().prop_map(Mutation::Remove),
        (any::<usize>(), text(), json_value())
            .prop_map(|(pick, key, value)| Mutation::Insert(pick, key, value)),
        (prop::sample::select(SIZE_FIELDS), edge_number())
            .prop_map(|(field, value)| Mutation::Size(field, value)),
    ]
}

/// Sets `pointer` in `document`, creating the objects on the way.
fn set_pointer(document: &mut Value, pointer: &str, value: Value) {
    let mut target = document;
    let parts: Vec<&str> = pointer.split('/').skip(1).collect();
    for (depth, part) in parts.iter().enumerate() {
        let last = depth + 1 == parts.len();
        if !target.is_object() && !target.is_array() {
            *target = json!({});
        }
        target = match target {
            Value::Array(items) => match part.parse::<usize>() {
                Ok(index) if index < items.len() => &mut items[index],
                _ => return,
            },
            Value::Object(map) => map.entry(part.to_string()).or_insert(Value::Null),
            _ => return,
        };
        if last {
            *target = value;
            return;
        }
    }
}

fn apply(document: &mut Value, mutation: &Mutation) {
    let mut all = Vec::new();
    pointers(document, String::new(), &mut all);
    match mutation {
        Mutation::Replace(pick, value) => {
            let pointer = &all[pick % all.len()];
            if let Some(target) = document.pointer_mut(pointer) {
                *target = value.clone();
            }
        }
        Mutation::Remove(pick) => {
            let pointer = &all[pick % all.len()];
            if let Some((parent, key)) = pointer.rsplit_once('/') {
                match document.pointer_mut(parent) {
                    Some(Value::Object(map)) => {
                        map.remove(key);
                    }
                    Some(Value::Array(items)) => {
                        if let Ok(index) = key.parse::<usize>() {
                            if index < items.len() {
                                items.remove(index);
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
        Mutation::Insert(pick, key, value) => {
            if let Some(Value::Object(map)) = document.pointer_mut(&all[pick % all.len()]) {
                map.insert(key.clone(), value.clone());
            }
        }
        Mutation::Size(field, value) => set_pointer(document, field, value.clone()),
    }
}

/// The documents mutations start from: every preset, and a faulted comparison with an
/// ensemble and a convergence study's worth of fields.
fn seeds() -> Vec<Value> {
    let mut seeds: Vec<Value> = PRESETS
        .iter()
        .map(|p| sim::presets::preset(p.name).expect("a preset"))
        .collect();
    let mut heavy = sim::presets::preset("example2").expect("a preset");
    heavy["ensemble"] = json!({"runs": 10, "seed": 3});
    heavy["compare"] = json!([
        {"name": "baseline", "overrides": {"controller": {"beta": 1.0}}},
        {"name": "euler", "overrides": {"sim": {"scheme": "euler_maruyama"}}}
    ]);
    seeds.push(heavy);
    seeds
}

/// Runs `prepare` and checks what a user would see of a rejection.
fn check(document: &Value) -> Result<(), TestCaseError> {
    let limits = Limits::default();
    let problems: Vec<Problem> = match sim::prepare(document, &limits) {
        Ok(_) => return Ok(()),
        Err(problems) => problems,
    };
    prop_assert!(!problems.is_empty(), "a rejection without a problem");
    for problem in &problems {
        prop_assert!(!problem.reason.is_empty(), "a problem without a reason");
        // Only a body that is not an object has no field to name.
        prop_assert!(
            !problem.path.is_empty() || !document.is_object(),
            "a problem without a field path: {problem}"
        );
    }
    Ok(())
}

#[test]
fn arbitrary_documents_are_answered_with_named_fields() {
    runner()
        .run(&json_value(), |document| check(&document))
        .unwrap();
    // Arbitrary objects under the preset form.
    runner()
        .run(&json_value(), |overrides| {
            check(&json!({"preset": "example1", "overrides": overrides}))
        })
        .unwrap();
}

#[test]
fn mutated_presets_are_answered_with_named_fields() {
    let seeds = seeds();
    let strategy = (
        prop::sample::select(seeds),
        prop::collection::vec(mutation(), 1..4),
    );
    runner()
        .run(&strategy, |(mut document, mutations)| {
            for mutation in &mutations {
                apply(&mut document, mutation);
            }
            check(&document)
        })
        .unwrap();
}

/// The sizes of the issue that aborted or froze the service: each is refused, naming
/// per_axis, without building the grid (10^12 points would be 8 TB).
#[test]
fn huge_network_grids_are_refused_before_they_are_built() {
    for per_axis in [
        json!(100_000_000u64),
        json!(1_000_000_000_000u64),
        json!(u64::MAX),
    ] {
        let body = json!({"preset": "example1", "overrides": {"controller": {"networks": [
            {"inputs": ["x1"], "width": 2.0, "grid": {"lo": -5, "hi": 5, "per_axis": per_axis}},
            {"inputs": ["x1", "x2", "theta1"], "width": 2.0, "grid": {"lo": -5, "hi": 5, "per_axis": 7}}
        ]}}});
        let problems = sim::prepare(&body, &Limits::default()).expect_err("refused");
        assert_eq!(problems.len(), 1, "{problems:?}");
        assert_eq!(problems[0].path, "controller.networks[0].grid.per_axis");
        assert!(problems[0].limit);
        assert!(
            problems[0].reason.contains("at most 1000000 nodes"),
            "{}",
            problems[0].reason
        );
    }
    // 1000^2 is exactly the limit and is accepted; 1001^2 is not.
    let grid = |per_axis: u64| {
        json!({"preset": "example1", "overrides": {"controller": {"networks": [
            {"inputs": ["x1", "yd"], "width": 2.0, "grid": {"lo": -5, "hi": 5, "per_axis": per_axis}},
            {"inputs": ["x1", "x2", "theta1"], "width": 2.0, "grid": {"lo": -5, "hi": 5, "per_axis": 7}}
        ]}}})
    };
    assert!(sim::prepare(&grid(1000), &Limits::default()).is_ok());
    let problems = sim::prepare(&grid(1001), &Limits::default()).expect_err("refused");
    assert!(problems[0].reason.contains("= 1002001"), "{:?}", problems);
}
