//! One `example1` run (50 s at dt = 0.001, samples every 0.01 s) three ways: the built-in
//! plant with factorised networks, the same with the networks' 49 + 343 centres listed
//! explicitly (the plain direct sum over nodes, the baseline), and the plant written as
//! expressions; and the values of t alone walked on the grid against their formulas at every
//! instant (`values_of_t`). Instructions a step: `bash benches/instructions.sh`.

use backstep::sim::{self, presets::preset, Limits};
use criterion::{criterion_group, criterion_main, Criterion};
use serde_json::{json, Value};

fn spec(document: &Value) -> sim::Spec {
    sim::validate(sim::parse_document(document).unwrap(), &Limits::default()).unwrap()
}

/// The grid network of the preset with every centre listed (row-major).
fn explicit(dims: usize) -> Value {
    let points: Vec<f64> = (0..7).map(|k| -5.0 + k as f64 * 10.0 / 6.0).collect();
    let mut centres = vec![vec![]];
    for _ in 0..dims {
        centres = centres
            .into_iter()
            .flat_map(|c: Vec<f64>| {
                points.iter().map(move |p| {
                    let mut next = c.clone();
                    next.push(*p);
                    next
                })
            })
            .collect();
    }
    json!(centres)
}

fn bench(c: &mut Criterion) {
    // The v1 loop (Euler–Maruyama, the law at every 1 ms step), whose figures docs/PERFORMANCE.md
    // keeps: the law's cost, not the scheme's.
    let mut factorised = preset("example1").unwrap();
    factorised["sim"]["scheme"] = json!("euler_maruyama");
    factorised["sim"]["control_dt"] = factorised["sim"]["dt"].clone();
    let mut direct = factorised.clone();
    for (j, dims) in [(0, 2), (1, 3)] {
        let network = &mut direct["controller"]["networks"][j];
        network.as_object_mut().unwrap().remove("grid");
        network["centres"] = explicit(dims);
    }
    let mut custom = factorised.clone();
    custom["plant"] = json!({
        "model": "custom",
        "drift": ["x1^2 + 5*x2 + 0.5*sin(x1^2)", "x2^2*sin(x2^2) + 3*u + sin(u^2)"],
        "diffusion": ["sin(x1)", "cos(x1*x2)"]
    });
    let mut group = c.benchmark_group("example1_50s");
    group.sample_size(20);
    for (name, document) in [
        ("factorised", &factorised),
        ("direct_sum_baseline", &direct),
        ("custom_expressions", &custom),
    ] {
        let spec = spec(document);
        group.bench_function(name, |b| {
            b.iter(|| {
                let outcome = sim::simulate(&spec, &mut ());
                assert_eq!(outcome.status, sim::Status::Completed);
                outcome.summary.output_index
            })
        });
    }
    group.finish();
    // The reference and the fault effectiveness walked on the grid (what runs use) against
    // the same from their formulas at every instant (`simulate_direct`, the baseline), on
    // the default preset (rk4, control_dt = dt) and on the v1 loop. The effectiveness tables
    // are built by the first iteration and then shared, as by the members of an ensemble.
    let mut group = c.benchmark_group("values_of_t");
    group.sample_size(20);
    for (name, document) in [
        ("preset", preset("example1").unwrap()),
        ("v1", factorised.clone()),
    ] {
        let spec = spec(&document);
        group.bench_function(format!("{name}_walked"), |b| {
            b.iter(|| sim::simulate(&spec, &mut ()).summary.output_index)
        });
        group.bench_function(format!("{name}_direct_baseline"), |b| {
            b.iter(|| sim::simulate_direct(&spec, &mut ()).summary.output_index)
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
