//! The report's data built from the studies: each section's cells and the findings and
//! conclusions, with the verdicts on the paper's orderings.

use super::{
    Claim, Conclusions, ConvergenceSection, CrossingFindings, CrossingMove, CrossingSection,
    ExampleSection, FigureRef, Findings, IndexRow, LargestMove, LimitDifference, LimitFinding,
    LimitSection, Movement, Ordering, Row, SampledFinding, SampledFindings, SampledSection,
    SpecLimit, V1Finding, V1Findings, V1Section,
};
use crate::report::crossing::{self, CrossingRow};
use crate::report::effect::{self, Size};
use crate::report::precision::Discretisation;
use crate::report::precision::PairedConvergence;
use crate::report::verdict::{Basis, StepDependence, Verdict};
use crate::report::{
    digits, halvings, ms, probability, significant, with_error, with_interval, with_n, Compared,
    Estimate, Example, Index, Model, ReportError, ReproduceArgs, Results, Verdicts, V1_DT,
};
use crate::sim::{self, Spec};
use crate::study::{Metric, Proportion, VariantStatistics};

/// The figures of an example's sampled-data section and of its crossing study.
pub(in crate::report) struct ExampleFigures<'a> {
    pub paper: &'a [(String, String)],
    pub crossing: &'a str,
    pub fronts: &'a str,
}

/// The representative path of an example's sampled-data model: the member whose
/// finite-time output index is the median, and its summary.
pub(in crate::report) struct Representative<'a> {
    pub member: usize,
    pub median_index: f64,
    pub summary: &'a sim::Summary,
}

/// The sections of one example.
pub(in crate::report) fn example_section(
    example: &Example,
    results: &Results,
    args: &ReproduceArgs,
    representative: &Representative,
    figures: &ExampleFigures,
) -> Result<ExampleSection, ReportError> {
    let verdicts = results.verdicts(example)?;
    Ok(ExampleSection {
        title: example.title.to_string(),
        sampled: sampled_section(example, results, &verdicts, args, representative, figures)?,
        convergence: convergence_section(results, args),
        v1: v1_section(example, results, &verdicts, args)?,
        limit: limit_section(example, results, &verdicts, args),
        crossing: crossing_section(results, figures.crossing),
        equal_effort: results.equal_effort.section(args.runs),
        baselines: results.baselines.section(example),
        control_period: results.control_period.section(),
        transient: results.transient.section(),
        gain_fronts: results.gain_fronts.section(figures.fronts),
    })
}

/// The rows of Table 1/2: both indices beside the paper's, with the verdict of `basis`.
fn index_rows(
    example: &Example,
    compared: &Compared,
    verdicts: &[Verdict; 2],
    basis: Basis,
    tracking: Option<f64>,
    cells: impl Fn(Index, [Option<Estimate>; 3]) -> [String; 3],
) -> Vec<IndexRow> {
    Index::BOTH
        .into_iter()
        .zip(verdicts)
        .map(|(index, verdict)| {
            let (proposed, existing) = index.paper(example);
            let [base, baseline, difference] = cells(index, compared.metric(index.metric(), None));
            IndexRow {
                label: index.label().to_string(),
                proposed: format!("{proposed:.4}"),
                existing: format!("{existing:.4}"),
                base,
                baseline,
                difference,
                size: size_text(compared, index, tracking),
                verdict: verdict.cell(index.paper_difference(example), basis),
            }
        })
        .collect()
}

/// The size of the paired difference of `index` against beta = 1's mean, what the paths
/// resolve, and for a small difference in control effort what perfect tracking alone costs
/// (`tracking`, the effort index of SPEC 2.6 of the input that makes y = y_d).
fn size_text(compared: &Compared, index: Index, tracking: Option<f64>) -> String {
    let metric = index.metric();
    let difference = compared
        .difference
        .and_then(|d| d.metric(metric))
        .and_then(|m| m.scalar());
    let baseline = compared.baseline.metric(metric).and_then(|m| m.scalar());
    let Some(size) = difference.zip(baseline).and_then(|(d, b)| Size::of(d, b)) else {
        return "n/a".into();
    };
    let mut text = size.text("beta = 1's mean");
    if size.is_small() {
        let base = compared.base.metric(metric).and_then(|m| m.scalar()?.mean);
        match (index, tracking, base) {
            (Index::Effort, Some(tracking), Some(base)) => text.push_str(&format!(
                "; small: perfect tracking of y_d alone needs an effort index of {} ({} % of \
                 the finite-time law's), so the index is mostly what the reference costs; \
                 beyond it the finite-time law spends {}, and the difference is {} % of that",
                digits(tracking),
                significant(100.0 * tracking / base, 3),
                digits(base - tracking),
                significant(100.0 * size.relative * size.baseline / (base - tracking), 2)
            )),
            _ => text.push_str(&format!(
                "; small: under {} % of the index",
                significant(100.0 * effect::SMALL, 1)
            )),
        }
    }
    text
}

/// The size of the deterministic limit's difference against beta = 1's limit; for a small
/// difference in control effort, beside what perfect tracking alone costs (`tracking`).
fn limit_size(study: &PairedConvergence, index: Index, tracking: Option<f64>) -> String {
    let difference = study.of_difference(index);
    let baseline = study.of_baseline(index);
    let relative = difference.limit / baseline.limit;
    let error = (difference.error_of_limit() + relative.abs() * baseline.error_of_limit())
        / baseline.limit.abs();
    let mut text = format!(
        "{} % ± {} % of beta = 1's limit; one noise-free run per level, so no paths to resolve",
        significant(100.0 * relative, 3),
        significant(100.0 * error, 2)
    );
    if relative.abs() < effect::SMALL {
        if let (Index::Effort, Some(tracking)) = (index, tracking) {
            let base = study.of_base(index).limit;
            text.push_str(&format!(
                "; small: perfect tracking of y_d alone needs {} ({} % of the finite-time \
                 law's limit); beyond it the finite-time law spends {}, and the difference is \
                 {} % of that",
                digits(tracking),
                significant(100.0 * tracking / base, 3),
                digits(base - tracking),
                significant(100.0 * difference.limit / (base - tracking), 2)
            ));
        }
    }
    text
}

/// The converged sampled-data model: Table 1/2 with intervals and discretisation errors,
/// the probabilities, the other metrics and the figures.
fn sampled_section(
    example: &Example,
    results: &Results,
    verdicts: &Verdicts,
    args: &ReproduceArgs,
    representative: &Representative,
    figures: &ExampleFigures,
) -> Result<SampledSection, ReportError> {
    let spec = &results.spec;
    let compared = Compared::of(&results.sampled)?;
    let convergence = &results.sampled_convergence;
    let indices = index_rows(
        example,
        &compared,
        &verdicts.sampled,
        Basis::Converged,
        effect::tracking_effort(spec),
        |index, [base, baseline, difference]| {
            let relative = |d: Discretisation| d.relative_error_at_dt();
            let base_error =
                relative(convergence.of_base(index)) * Estimate::mean_or_nan(base).abs();
            let baseline_error =
                relative(convergence.of_baseline(index)) * Estimate::mean_or_nan(baseline).abs();
            let difference_error = convergence.of_difference(index).error_at_dt();
            [
                with_error(base, base_error),
                with_error(baseline, baseline_error),
                with_error(difference, difference_error),
            ]
        },
    );
    type Event = fn(&VariantStatistics) -> &Proportion;
    let events: [(&str, Event); 4] = [
        ("Barrier crossed (run ended, \\|z_i\\| >= kb_i)", |v| {
            &v.p_barrier_crossed
        }),
        (
            "State violation (some \\|x_i\\| >= kc_i at some step)",
            |v| &v.p_state_violation,
        ),
        ("Diverged", |v| &v.p_diverged),
        ("Completed to t_end", |v| &v.p_completed),
    ];
    let probabilities = events
        .into_iter()
        .map(|(label, event)| Row {
            label: label.to_string(),
            cells: vec![
                probability(event(compared.base)),
                probability(event(compared.baseline)),
            ],
        })
        .collect();
    let metric_row = |label: String, metric: Metric, channel: Option<usize>| Row {
        label,
        cells: compared
            .metric(metric, channel)
            .into_iter()
            .map(with_n)
            .collect(),
    };
    let settling = format!(
        "Settling time, \\|z1\\| < {} for the last {} s at least [s]",
        spec.settling_band,
        spec.input.sim.settling_dwell.unwrap_or(0.1 * spec.t_end)
    );
    let mut metrics: Vec<Row> = [
        ("IAE [s]".to_string(), Metric::Iae),
        (settling, Metric::SettlingTime),
        (
            "Time outside the constraints [s]".to_string(),
            Metric::StateViolationDuration,
        ),
        (
            "First state violation [s]".to_string(),
            Metric::StateViolationTime,
        ),
        ("End time [s]".to_string(), Metric::EndTime),
    ]
    .into_iter()
    .map(|(label, metric)| metric_row(label, metric, None))
    .collect();
    for (label, metric) in [
        ("max \\|x{}\\|", Metric::MaxAbsX),
        ("max \\|z{}\\|", Metric::MaxAbsZ),
        (
            "min barrier margin kb{} - \\|z{}\\|",
            Metric::MinBarrierMargin,
        ),
    ] {
        for i in 0..spec.n {
            let label = label.replace("{}", &(i + 1).to_string());
            metrics.push(metric_row(label, metric, Some(i)));
        }
    }
    Ok(SampledSection {
        preset: example.preset.to_string(),
        control_dt: spec.numerics.control_dt.to_string(),
        scheme: scheme_name(spec),
        dt: spec.dt.to_string(),
        t_end: spec.t_end.to_string(),
        sample_dt: spec.sample_dt.to_string(),
        x0: format!("{:?}", spec.x0),
        intensity: spec.intensity.to_string(),
        runs: results.sampled.runs,
        seed: args.seed,
        dt_ms: ms(spec.dt),
        members: convergence.members(),
        indices,
        table: example.table.to_string(),
        probabilities,
        metrics,
        kc: format!("{:?}", spec.kc.clone().unwrap_or_default()),
        kb: format!("{:?}", spec.controller.kb),
        representative: representative.member,
        noise_seed: sim::member_seed(args.seed, representative.member as u64),
        median_index: digits(representative.median_index),
        effort: digits(representative.summary.control_effort_index),
        ended: representative
            .summary
            .ended_at
            .as_ref()
            .map_or("completed", |e| e.reason.as_str())
            .to_string(),
        figures: figures
            .paper
            .iter()
            .map(|(file, caption)| FigureRef {
                file: file.clone(),
                caption: caption.clone(),
            })
            .collect(),
    })
}

/// The scheme of a spec as its JSON name.
fn scheme_name(spec: &Spec) -> String {
    serde_json::to_value(spec.input.sim.scheme)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

/// Section 2: the convergence study behind the sampled-data model's errors.
fn convergence_section(results: &Results, args: &ReproduceArgs) -> ConvergenceSection {
    let study = &results.sampled_convergence;
    ConvergenceSection {
        members: study.members(),
        dt_ms: ms(results.spec.dt),
        halvings: halvings(args.levels),
        control_ms: ms(results.spec.numerics.control_dt),
        table: study.table(true),
    }
}

/// How far the v1 model's finite-time mean of `index` moves from dt to the finest level of
/// its refinement, and that change over the half-width of the interval of its mean at dt.
fn v1_movement(results: &Results, index: Index) -> (f64, f64) {
    let values = results.v1_convergence.of_base(index).values;
    let change = values[values.len() - 1] - values[0];
    let half_width = Compared::of(&results.v1)
        .ok()
        .and_then(|c| c.metric(index.metric(), None)[0])
        .and_then(|e| e.ci95)
        .map_or(f64::NAN, |[lo, hi]| (hi - lo) / 2.0);
    (change, change.abs() / half_width)
}

/// Section 3: the v1 model at dt = 1 ms on every path, and its refinement.
fn v1_section(
    example: &Example,
    results: &Results,
    verdicts: &Verdicts,
    args: &ReproduceArgs,
) -> Result<V1Section, ReportError> {
    let compared = Compared::of(&results.v1)?;
    let indices = index_rows(
        example,
        &compared,
        &verdicts.v1,
        Basis::AtOwnStep,
        effect::tracking_effort(&results.spec),
        |_, cells| cells.map(with_interval),
    );
    let refinement = &results.v1_convergence;
    let finest = refinement.dts().len() - 1;
    let moved = Index::BOTH
        .into_iter()
        .map(|index| {
            let (change, ratio) = v1_movement(results, index);
            Movement {
                name: index.name().to_string(),
                change: digits(change),
                from_ms: ms(refinement.dts()[0]),
                to_ms: ms(refinement.dts()[finest]),
                half_widths: format!("{ratio:.1}"),
            }
        })
        .collect();
    Ok(V1Section {
        preset: example.preset.to_string(),
        dt: V1_DT.to_string(),
        dt_ms: ms(V1_DT),
        runs: results.v1.runs,
        seed: args.seed,
        indices,
        t_end: results.spec.t_end.to_string(),
        crossed_base: probability(&compared.base.p_barrier_crossed),
        crossed_baseline: probability(&compared.baseline.p_barrier_crossed),
        members: refinement.members(),
        moved,
        table: refinement.table(false),
    })
}

/// Section 4: the noise-free continuous-time limit of both laws.
fn limit_section(
    example: &Example,
    results: &Results,
    verdicts: &Verdicts,
    args: &ReproduceArgs,
) -> LimitSection {
    let study = &results.limit;
    LimitSection {
        preset: example.preset.to_string(),
        dt_ms: ms(args.limit_dt),
        halvings: halvings(args.limit_levels),
        table: study.table(true),
        spec_limit: example.spec_limit.map(|(output, effort)| SpecLimit {
            output: output.to_string(),
            effort: effort.to_string(),
            output_here: study.of_base(Index::Output).limit_with_uncertainty(),
            effort_here: study.of_base(Index::Effort).limit_with_uncertainty(),
        }),
        differences: Index::BOTH
            .into_iter()
            .zip(&verdicts.limit)
            .map(|(index, verdict)| LimitDifference {
                label: index.label().to_string(),
                difference: study.of_difference(index).limit_with_uncertainty(),
                size: limit_size(study, index, effect::tracking_effort(&results.spec)),
                verdict: verdict.cell(index.paper_difference(example), Basis::Deterministic),
            })
            .collect(),
    }
}

/// Section 5: the crossing probability against the noise intensity.
fn crossing_section(results: &Results, figure: &str) -> CrossingSection {
    let sweep = &results.crossing;
    CrossingSection {
        horizon: sweep.horizon.to_string(),
        runs: sweep.runs,
        seed: seed_of(results),
        coarse_ms: ms(sweep.coarse_dt),
        fine_ms: ms(sweep.fine_dt),
        refinement: crossing::REFINEMENT,
        table: sweep.table(),
        figure: figure.to_string(),
    }
}

/// The ensemble seed of an example's studies.
fn seed_of(results: &Results) -> u64 {
    results
        .spec
        .input
        .ensemble
        .as_ref()
        .map_or(results.spec.seed, |e| e.seed)
}

/// One example's findings: the sampled-data model, the continuous limit, the v1 model and
/// the crossings, each with its numbers.
pub(super) fn findings(
    example: &Example,
    results: &Results,
    args: &ReproduceArgs,
) -> Result<Findings, ReportError> {
    let verdicts = results.verdicts(example)?;
    let sampled = Compared::of(&results.sampled)?;
    let v1 = Compared::of(&results.v1)?;
    let convergence = &results.sampled_convergence;
    let (proposed, existing) = (example.paper_proposed, example.paper_existing);

    let sampled_indices = Index::BOTH
        .into_iter()
        .zip(&verdicts.sampled)
        .map(|(index, verdict)| {
            let [base, baseline, difference] = sampled.metric(index.metric(), None);
            let error = |d: Discretisation, e: Option<Estimate>| {
                d.relative_error_at_dt() * Estimate::mean_or_nan(e).abs()
            };
            let difference_error = convergence.of_difference(index);
            SampledFinding {
                name: capitalise(index.name()),
                base: with_error(base, error(convergence.of_base(index), base)),
                baseline: with_error(baseline, error(convergence.of_baseline(index), baseline)),
                difference: with_interval(difference),
                difference_error: significant(difference_error.error_at_dt(), 2),
                method: difference_error.method(),
                size: size_text(&sampled, index, effect::tracking_effort(&results.spec)),
                verdict: verdict.word().to_string(),
                reason: verdict.reason(Basis::Converged).to_string(),
            }
        })
        .collect();
    let crossed = |v: &VariantStatistics| probability(&v.p_barrier_crossed);
    let violated = |v: &VariantStatistics| probability(&v.p_state_violation);

    let limit = Index::BOTH
        .into_iter()
        .zip(&verdicts.limit)
        .map(|(index, verdict)| LimitFinding {
            name: capitalise(index.name()),
            base: results.limit.of_base(index).limit_with_uncertainty(),
            baseline: results.limit.of_baseline(index).limit_with_uncertainty(),
            difference: results.limit.of_difference(index).limit_with_uncertainty(),
            size: limit_size(
                &results.limit,
                index,
                effect::tracking_effort(&results.spec),
            ),
            verdict: verdict.word().to_string(),
            reason: verdict.reason(Basis::Deterministic).to_string(),
        })
        .collect();

    let refinement = &results.v1_convergence;
    let finest = refinement.dts().len() - 1;
    let v1_indices = Index::BOTH
        .into_iter()
        .zip(&verdicts.v1)
        .map(|(index, verdict)| {
            let [_, _, difference] = v1.metric(index.metric(), None);
            let base = refinement.of_base(index);
            let levels = refinement.of_difference(index);
            V1Finding {
                name: capitalise(index.name()),
                lower_name: index.name().to_string(),
                difference: with_interval(difference),
                verdict: verdict.word().to_string(),
                members: refinement.members(),
                first: digits(base.values[0]),
                finest: digits(base.values[finest]),
                difference_first: digits(levels.values[0]),
                difference_finest: digits(levels.values[finest]),
            }
        })
        .collect();
    let ratio = |index| format!("{:.1}", v1_movement(results, index).1);

    let sweep = &results.crossing;
    let models = [crossing::COLUMNS[0].0, crossing::COLUMNS[2].0]
        .into_iter()
        .map(|model| {
            let moved: Vec<String> = sweep
                .rows
                .iter()
                .filter(|r| {
                    matches!(
                        r.dependence(model),
                        StepDependence::Falls | StepDependence::Rises
                    )
                })
                .map(|r| format!("{} ({})", r.intensity, r.dependence(model).word()))
                .collect();
            CrossingMove {
                model: model.short().to_string(),
                coarse_ms: ms(sweep.coarse_dt),
                fine_ms: ms(sweep.fine_dt),
                moved: (!moved.is_empty()).then(|| moved.join(", ")),
            }
        })
        .collect();
    let largest = sweep
        .rows
        .iter()
        .max_by(|a, b| {
            let change = |r: &CrossingRow| {
                (r.p_barrier_crossed[0].p.unwrap_or(0.0) - r.p_barrier_crossed[1].p.unwrap_or(0.0))
                    .abs()
            };
            change(a).total_cmp(&change(b))
        })
        .map(|row| LargestMove {
            intensity: row.intensity.to_string(),
            p: row.p_barrier_crossed.iter().map(probability).collect(),
        });

    Ok(Findings {
        title: example.title.to_string(),
        table: example.table.to_string(),
        paper: [proposed.0, existing.0, proposed.1, existing.1].map(|v| format!("{v:.4}")),
        sampled: SampledFindings {
            runs: results.sampled.runs,
            dt_ms: ms(results.spec.dt),
            members: convergence.members(),
            indices: sampled_indices,
            t_end: results.spec.t_end.to_string(),
            crossed: [crossed(sampled.base), crossed(sampled.baseline)],
            violated: [violated(sampled.base), violated(sampled.baseline)],
        },
        limit,
        limit_ms: ms(args.limit_dt),
        v1: V1Findings {
            dt_ms: ms(V1_DT),
            runs: results.v1.runs,
            indices: v1_indices,
            first_ms: ms(refinement.dts()[0]),
            finest_ms: ms(refinement.dts()[finest]),
            half_widths: [ratio(Index::Output), ratio(Index::Effort)],
        },
        crossing: CrossingFindings {
            horizon: sweep.horizon.to_string(),
            runs: sweep.runs,
            intensities: format!("{:?}", example.intensities),
            models,
            largest,
        },
        equal_effort: results.equal_effort.sentence(),
        baselines: results.baselines.sentences(),
        control_period: results.control_period.sentence(),
        transient: results.transient.sentence(),
    })
}

fn capitalise(text: &str) -> String {
    let mut chars = text.chars();
    chars
        .next()
        .map_or_else(String::new, |c| c.to_uppercase().chain(chars).collect())
}

/// What the numbers support, over both examples: each ordering stated only where it holds.
pub(super) fn conclusions(
    examples: &[(&Example, Results, ExampleSection)],
) -> Result<Conclusions, ReportError> {
    let mut orderings = Vec::new();
    for (k, index) in Index::BOTH.into_iter().enumerate() {
        for (model, basis, pick) in [
            (
                "the converged sampled-data model (in dt, at Tc = 1 ms)",
                Basis::Converged,
                (|v: &Verdicts, k: usize| v.sampled[k]) as fn(&Verdicts, usize) -> Verdict,
            ),
            (
                "the noise-free continuous-time limit",
                Basis::Deterministic,
                |v, k| v.limit[k],
            ),
        ] {
            let mut holds = Vec::new();
            let mut reversed = Vec::new();
            let mut unresolved = Vec::new();
            for (example, results, _) in examples {
                match pick(&results.verdicts(example)?, k) {
                    Verdict::Holds => holds.push((example.short, index.claim(example, false))),
                    Verdict::Reversed => reversed.push((example.short, index.claim(example, true))),
                    v => unresolved.push(format!("{} ({})", example.short, v.reason(basis))),
                }
            }
            // The same claim for every example where the ordering holds (or is reversed).
            let claim = |list: &[(&str, String)], verdict: Verdict| {
                let (_, claim) = list.first()?;
                let names: Vec<&str> = list.iter().map(|(name, _)| *name).collect();
                Some(Claim {
                    claim: claim.clone(),
                    examples: names.join(" and "),
                    reason: verdict.reason(basis).to_string(),
                })
            };
            orderings.push(Ordering {
                model: model.to_string(),
                holds: claim(&holds, Verdict::Holds),
                reversed: claim(&reversed, Verdict::Reversed),
                index: index.name().to_string(),
                unresolved,
            });
        }
    }
    // Whether the output-index advantage survives when beta = 1 may spend as much effort.
    let equal_effort = examples
        .iter()
        .map(|(example, results, _)| {
            format!("{}: {}", example.short, results.equal_effort.sentence())
        })
        .collect();
    // How often the crossing probability moves with dt, per model.
    let moved = |model: Model| {
        let rows: Vec<&crossing::CrossingRow> = examples
            .iter()
            .flat_map(|(_, r, _)| &r.crossing.rows)
            .collect();
        let count = rows
            .iter()
            .filter(|r| r.dependence(model) != StepDependence::NotResolved)
            .count();
        format!("{count} of {}", rows.len())
    };
    let ratios = examples
        .iter()
        .map(|(example, results, _)| {
            let compared = Compared::of(&results.sampled)?;
            let mean =
                |index: Index| Estimate::mean_or_nan(compared.metric(index.metric(), None)[0]);
            Ok(format!(
                "{} {:.1} and {:.1} times",
                example.short,
                mean(Index::Output) / example.paper_proposed.0,
                mean(Index::Effort) / example.paper_proposed.1
            ))
        })
        .collect::<Result<_, ReportError>>()?;
    let first_crossing = examples.first().map(|(_, r, _)| &r.crossing);
    Ok(Conclusions {
        orderings,
        equal_effort,
        v1_half_widths: examples
            .iter()
            .map(|(example, results, _)| {
                format!(
                    "{:.1} and {:.1} ({})",
                    v1_movement(results, Index::Output).1,
                    v1_movement(results, Index::Effort).1,
                    example.short
                )
            })
            .collect(),
        coarse_ms: first_crossing.map_or(String::new(), |c| ms(c.coarse_dt)),
        fine_ms: first_crossing.map_or(String::new(), |c| ms(c.fine_dt)),
        v1_moved: moved(Model::V1),
        sampled_moved: moved(Model::SampledData),
        ratios,
    })
}
