//! Tests of members in batches (SPEC 6.1): a member's run is the same bits alone and in
//! any lane of any batch, whatever its neighbours do; and a single run (the scalar loop,
//! the platform's functions) is the member with its seed to 1e-13 of each quantity's scale.

use serde_json::{json, Value};

use super::batch::{self, LANES};
use super::*;

fn spec_of(document: &Value) -> Spec {
    let input = parse_document(document).expect("parses");
    validate(input, &Limits::default()).expect("valid")
}

/// The preset example1 past the fault's onset (rk4, the law every step), short.
fn example1(t_end: f64) -> Value {
    let mut document = presets::preset("example1").unwrap();
    document["sim"]["t_end"] = json!(t_end);
    document["sim"]["sample_dt"] = json!(0.01);
    document
}

/// Records every sample, and stops the run after `stop_after` samples when set.
#[derive(Default)]
struct Watch {
    recorder: Recorder,
    stop_after: Option<usize>,
    samples: usize,
}

impl Observer for Watch {
    fn sample(&mut self, sample: &[f64]) -> Flow {
        self.recorder.sample(sample);
        self.samples += 1;
        match self.stop_after {
            Some(limit) if self.samples >= limit => Flow::Stop,
            _ => Flow::Continue,
        }
    }
}

fn watch(stop_after: Option<usize>) -> Watch {
    Watch {
        stop_after,
        ..Watch::default()
    }
}

/// The bits of an outcome (but its wall time) and of every recorded sample.
fn bits(outcome: &Outcome, watch: &Watch) -> (String, Vec<Vec<u64>>) {
    let mut outcome = outcome.clone();
    outcome.summary.wall_ms = 0.0;
    let samples = watch
        .recorder
        .columns
        .iter()
        .map(|column| column.iter().map(|v| v.to_bits()).collect())
        .collect();
    // Debug prints every f64 exactly (shortest round trip).
    (format!("{outcome:?}"), samples)
}

/// `spec` with `seed`, marked as a member run alone (what `study::member_spec` gives).
fn member(spec: &Spec, seed: u64) -> Spec {
    let mut member = spec.with_seed(seed);
    member.member = true;
    member
}

/// Each member run alone by `simulate`, with `stops[i]` for its observer.
fn alone(spec: &Spec, seeds: &[u64], stops: &[Option<usize>]) -> Vec<(String, Vec<Vec<u64>>)> {
    seeds
        .iter()
        .zip(stops)
        .map(|(&seed, &stop)| {
            let mut observer = watch(stop);
            let outcome = simulate(&member(spec, seed), &mut observer);
            bits(&outcome, &observer)
        })
        .collect()
}

/// The members in batches of `L` lanes (AVX2 when the processor has it), and by the
/// default target's code.
fn batched<const L: usize>(
    spec: &Spec,
    seeds: &[u64],
    stops: &[Option<usize>],
) -> Vec<Vec<(String, Vec<Vec<u64>>)>> {
    let mut runs = Vec::new();
    for portable in [false, true] {
        let mut observers: Vec<Watch> = stops.iter().map(|&stop| watch(stop)).collect();
        let outcomes = if portable {
            batch::portable::<L, _>(spec, seeds, &mut observers)
        } else {
            batch::by_plant::<L, _>(spec, seeds, &mut observers)
        };
        runs.push(
            outcomes
                .iter()
                .zip(&observers)
                .map(|(outcome, observer)| bits(outcome, observer))
                .collect(),
        );
    }
    runs
}

/// Every member of `seeds` alone = the same member in batches of 1 and LANES lanes,
/// with its neighbours in the given order and reversed, by either instruction set.
fn assert_batches_are_alone(spec: &Spec, seeds: &[u64], stops: &[Option<usize>]) {
    assert!(batch::supports(spec));
    let expected = alone(spec, seeds, stops);
    let reversed: (Vec<u64>, Vec<Option<usize>>) = (
        seeds.iter().rev().copied().collect(),
        stops.iter().rev().copied().collect(),
    );
    let mut expected_reversed = expected.clone();
    expected_reversed.reverse();
    for (label, runs) in [
        ("1 lane", batched::<1>(spec, seeds, stops)),
        ("LANES", batched::<LANES>(spec, seeds, stops)),
    ] {
        for run in runs {
            for (member, (got, want)) in run.iter().zip(&expected).enumerate() {
                assert!(
                    got == want,
                    "{label}, member {member}: {got:?}\nvs alone {want:?}"
                );
            }
        }
    }
    let runs = batched::<LANES>(spec, &reversed.0, &reversed.1);
    for run in runs {
        assert!(run == expected_reversed, "reversed order");
    }
}

/// The preset, six members (so that lanes refill): each member's outcome and every sample
/// are the bits of its run alone, at every width, in any order.
#[test]
fn a_member_alone_is_the_member_in_any_lane_of_any_batch() {
    let spec = spec_of(&example1(10.5));
    let seeds: Vec<u64> = (0..6).map(|k| member_seed(7, k)).collect();
    assert_batches_are_alone(&spec, &seeds, &[None; 6]);
}

/// Members that end early (a barrier crossed, an observer's stop) leave their lane to the
/// next member, and the others get the bits of their runs alone.
#[test]
fn members_that_end_early_change_nothing_for_the_others() {
    // Loud noise drives most members through their barrier within a few seconds.
    let mut document = example1(4.0);
    document["noise"]["intensity"] = json!(1.0);
    let spec = spec_of(&document);
    let seeds: Vec<u64> = (0..9).map(|k| member_seed(3, k)).collect();
    // Member 1 completes; the others cross their barrier after 0.47 s or later, so
    // member 2 is stopped by its observer first (0.39 s) and member 6 perhaps.
    let mut stops = vec![None; 9];
    stops[2] = Some(40);
    stops[6] = Some(150);
    let ends: Vec<Status> = seeds
        .iter()
        .zip(&stops)
        .map(|(&seed, &stop)| simulate(&member(&spec, seed), &mut watch(stop)).status)
        .collect();
    assert!(ends.contains(&Status::BarrierCrossed), "{ends:?}");
    assert!(ends.contains(&Status::Completed), "{ends:?}");
    assert_eq!(ends[2], Status::Cancelled);
    assert_batches_are_alone(&spec, &seeds, &stops);
}

/// The manipulator under Euler–Maruyama with the law every fourth step and the quartic law
/// without adaptation: lanes that refill run at other phases of the control period, and
/// their members still get the bits of their runs alone.
#[test]
fn other_plants_schemes_and_laws_batch_alike() {
    let mut document = presets::preset("example2").unwrap();
    document["sim"]["t_end"] = json!(10.5);
    document["sim"]["scheme"] = json!("euler_maruyama");
    document["sim"]["dt"] = json!(0.001);
    document["sim"]["control_dt"] = json!(0.004);
    document["sim"]["sample_dt"] = json!(0.004);
    let spec = spec_of(&document);
    let seeds: Vec<u64> = (0..5).map(|k| member_seed(11, k)).collect();
    let mut stops = vec![None; 5];
    stops[0] = Some(101);
    assert_batches_are_alone(&spec, &seeds, &stops);
    let mut quartic = spec.clone();
    quartic.controller = spec
        .controller
        .clone()
        .with_barrier(false)
        .with_adapt(false);
    assert_batches_are_alone(&quartic, &seeds, &stops);
}

/// What does not batch runs the scalar loop, a member too; a single run of what batches
/// runs it as well.
#[test]
fn unsupported_configurations_and_single_runs_run_the_scalar_loop() {
    for (scheme, control_dt) in [("milstein", 0.001), ("rk4", 0.0), ("dopri5", 0.001)] {
        let mut document = example1(1.0);
        document["sim"]["scheme"] = json!(scheme);
        document["sim"]["control_dt"] = json!(control_dt);
        let Ok(spec) = parse_document(&document).and_then(|i| validate(i, &Limits::default()))
        else {
            continue;
        };
        assert!(!batch::supports(&spec), "{scheme}");
        let mut a = Recorder::default();
        let one = simulate(&member(&spec, spec.seed), &mut a);
        let mut b = Recorder::default();
        let scalar = stepper::simulate_scalar(&spec, &mut b);
        assert_eq!(one.final_state, scalar.final_state, "{scheme}");
        assert_eq!(a.columns, b.columns, "{scheme}");
    }
    let spec = spec_of(&example1(1.0));
    assert!(batch::supports(&spec) && !spec.member);
    let (mut a, mut b) = (Recorder::default(), Recorder::default());
    let single = simulate(&spec, &mut a);
    let scalar = stepper::simulate_scalar(&spec, &mut b);
    assert_eq!(single.final_state, scalar.final_state);
    assert_eq!(a.columns, b.columns);
}

/// A member alone (the batched loop: own exp, ln, sin/cos) against the single run with its
/// seed (the scalar loop: the platform's) on both presets: every sample column and the
/// final state within 1e-13 of its scale (SPEC 6.1; measured 4.54e-15 and 1.43e-15).
#[test]
fn single_runs_are_the_members_to_1e_13() {
    for document in [example1(10.5), {
        let mut d = presets::preset("example2").unwrap();
        d["sim"]["t_end"] = json!(10.5);
        d
    }] {
        let spec = spec_of(&document);
        let (mut a, mut b) = (Recorder::default(), Recorder::default());
        let batched = simulate(&member(&spec, spec.seed), &mut a);
        let scalar = simulate(&spec, &mut b);
        assert_eq!(batched.status, scalar.status);
        let mut worst = 0.0f64;
        let mut differ = 0usize;
        let columns = a.columns.iter().zip(&b.columns);
        for (x, y) in columns.chain([(&batched.final_state, &scalar.final_state)]) {
            assert_eq!(x.len(), y.len());
            let scale = y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for (x, y) in x.iter().zip(y) {
                worst = worst.max((x - y).abs() / scale);
                differ += usize::from(x != y);
            }
        }
        println!("largest relative difference {worst:e}, {differ} values differ");
        assert!(worst <= 1e-13, "{worst:e}");
        // The own functions are not the platform's to the bit: the test compares something.
        assert!(differ > 0);
    }
}

/// The summary of a member alone (the batched loop: the extremes folded in lanes, SPEC 6.1)
/// against the single run with its seed (the scalar loop's `Metrics` step by step): the
/// extremes, the indices and the least gain within 1e-13 of their scale, the times of the
/// settling band, the least gain and a state violation the same.
fn assert_summaries_agree(batched: &Summary, scalar: &Summary, case: &str) {
    let close = |x: f64, y: f64, what: &str| {
        let scale = y.abs().max(1.0);
        assert!(
            (x - y).abs() <= 1e-13 * scale,
            "{case}: {what} {x:e} against {y:e}"
        );
    };
    for (what, x, y) in [
        ("max_abs_z", &batched.max_abs_z, &scalar.max_abs_z),
        ("max_abs_x", &batched.max_abs_x, &scalar.max_abs_x),
        (
            "min_barrier_margin",
            &batched.min_barrier_margin,
            &scalar.min_barrier_margin,
        ),
        (
            "max_abs_alpha",
            &batched.max_abs_alpha,
            &scalar.max_abs_alpha,
        ),
    ] {
        assert_eq!(x.len(), y.len(), "{case}: {what}");
        for (&x, &y) in x.iter().zip(y) {
            close(x, y, what);
        }
    }
    close(batched.max_blf, scalar.max_blf, "max_blf");
    close(batched.output_index, scalar.output_index, "output_index");
    close(
        batched.control_effort_index,
        scalar.control_effort_index,
        "control_effort_index",
    );
    let gain = (batched.min_control_gain, scalar.min_control_gain);
    let (Some(x), Some(y)) = gain else {
        panic!("{case}: a least control gain in both: {gain:?}");
    };
    close(x, y, "min_control_gain");
    assert_eq!(
        batched.min_control_gain_time, scalar.min_control_gain_time,
        "{case}"
    );
    assert_eq!(batched.settling_time, scalar.settling_time, "{case}");
    assert_eq!(batched.steps, scalar.steps, "{case}");
    match (&batched.state_violation, &scalar.state_violation) {
        (None, None) => {}
        (Some(x), Some(y)) => {
            assert_eq!(
                (x.time, x.channel, x.bound),
                (y.time, y.channel, y.bound),
                "{case}"
            );
            assert_eq!(x.duration, y.duration, "{case}");
            close(x.value, y.value, "state_violation.value");
        }
        other => panic!("{case}: a state violation in one only: {other:?}"),
    }
}

/// The members' metrics, folded in lanes, are the scalar loop's: both presets, and
/// Example 1 with state constraints it violates (the run going on, and stopping).
#[test]
fn members_metrics_are_the_single_runs() {
    let mut tight = example1(10.5);
    tight["constraints"]["kc"] = json!([1.02, 0.5]);
    let mut stop = tight.clone();
    stop["sim"]["on_state_violation"] = json!("stop");
    let mut example2 = presets::preset("example2").unwrap();
    example2["sim"]["t_end"] = json!(10.5);
    for (case, document) in [
        ("example1", example1(10.5)),
        ("example2", example2),
        ("violated", tight),
        ("stopped", stop),
    ] {
        let spec = spec_of(&document);
        let batched = simulate(&member(&spec, spec.seed), &mut Recorder::default());
        let scalar = simulate(&spec, &mut Recorder::default());
        assert_eq!(batched.status, scalar.status, "{case}");
        assert_summaries_agree(&batched.summary, &scalar.summary, case);
        if case != "example1" && case != "example2" {
            let violation = scalar.summary.state_violation.as_ref();
            assert!(violation.is_some(), "{case}: the constraints are violated");
        }
    }
}
