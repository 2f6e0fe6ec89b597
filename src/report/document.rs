//! The text of docs/REPRODUCTION.md: the findings with their numbers, the sections of each
//! example (the sampled-data model, its discretisation error, the v1 model, the
//! continuous-time limit, the crossing study) and the notes on method.

use std::fmt::Write as _;

use super::crossing::{self, CrossingRow};
use super::precision::Discretisation;
use super::verdict::{Basis, StepDependence, Verdict};
use super::{
    digits, halvings, ms, probability, significant, with_error, with_interval, with_n, Compared,
    Estimate, Example, Index, Model, ReproduceArgs, Results, Verdicts, V1_DT,
};
use crate::sim::{self, Spec};
use crate::study::{Metric, Proportion, VariantStatistics};

/// The converged sampled-data model: Table 1/2 with intervals and discretisation errors,
/// the probabilities, the other metrics and the figures.
pub(super) fn sampled_section(
    example: &Example,
    results: &Results,
    verdicts: &Verdicts,
    args: &ReproduceArgs,
    (representative, median_index): (usize, f64),
    representative_summary: &sim::Summary,
    figures: &[(String, String)],
) -> Result<String, String> {
    let spec = &results.spec;
    let compared = Compared::of(&results.sampled)?;
    let runs = results.sampled.runs;
    let convergence = &results.sampled_convergence;
    let dt_ms = ms(spec.dt);
    let mut s = String::new();
    let _ = writeln!(s, "### 1. The converged sampled-data model (the preset)\n");
    let _ = writeln!(
        s,
        "Preset `{}` as it is: the controller sampled every {} s and held (SPEC 6.1), the state \
         integrated by `{}` at dt = {} s (t_end = {} s, samples every {} s, x(0) = {:?}, noise \
         intensity {}); {runs} paired paths, ensemble seed {}. Each cell is the mean over the \
         paths with its 95% Student-t interval, then ± its discretisation error at dt = {dt_ms} \
         ms from the convergence study of section 2 (the relative error of the mean over its \
         {} paths, applied to this mean; for the difference, the error of the paired \
         difference itself). The paired difference is finite-time minus beta = 1 on the same \
         Brownian path, member by member.\n",
        example.preset,
        spec.numerics.control_dt,
        scheme_name(spec),
        spec.dt,
        spec.t_end,
        spec.sample_dt,
        spec.x0,
        spec.intensity,
        args.seed,
        convergence.members(),
    );
    let _ = writeln!(
        s,
        "| Index | Paper, proposed | Paper, existing [48] | Finite-time law (beta = 118/121) | Baseline (beta = 1) | Paired difference | Paper's ordering |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---|");
    for (k, index) in Index::BOTH.into_iter().enumerate() {
        let [base, baseline, difference] = compared.metric(index.metric(), None);
        let (proposed, existing) = index.paper(example);
        let relative = |d: Discretisation| d.relative_error_at_dt();
        let base_error = relative(convergence.of_base(index)) * Estimate::mean_or_nan(base).abs();
        let baseline_error =
            relative(convergence.of_baseline(index)) * Estimate::mean_or_nan(baseline).abs();
        let difference_error = convergence.of_difference(index).error_at_dt();
        let _ = writeln!(
            s,
            "| {} | {proposed:.4} | {existing:.4} | {} | {} | {} | {} |",
            index.label(),
            with_error(base, base_error),
            with_error(baseline, baseline_error),
            with_error(difference, difference_error),
            verdicts.sampled[k].cell(index.paper_difference(example), Basis::Converged),
        );
    }
    let _ = writeln!(
        s,
        "\n{} of the paper, for comparison with the finite-time and baseline columns.\n",
        example.table
    );

    let _ = writeln!(s, "Probabilities over the paths (95% Wilson intervals):\n");
    let _ = writeln!(s, "| | Finite-time law | Baseline (beta = 1) |");
    let _ = writeln!(s, "|---|---:|---:|");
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
    for (label, event) in events {
        let _ = writeln!(
            s,
            "| {label} | {} | {} |",
            probability(event(compared.base)),
            probability(event(compared.baseline))
        );
    }
    let _ = writeln!(s, "\nOther metrics of SPEC 2.6 (mean [95% interval]; over the paths where the metric exists, n):\n");
    let _ = writeln!(
        s,
        "| Metric | Finite-time law | Baseline (beta = 1) | Paired difference |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|");
    let settling = format!(
        "Settling time, \\|z1\\| < {} for the last {} s at least [s]",
        spec.settling_band,
        spec.input.sim.settling_dwell.unwrap_or(0.1 * spec.t_end)
    );
    for (label, metric) in [
        ("IAE [s]", Metric::Iae),
        (settling.as_str(), Metric::SettlingTime),
        (
            "Time outside the constraints [s]",
            Metric::StateViolationDuration,
        ),
        ("First state violation [s]", Metric::StateViolationTime),
        ("End time [s]", Metric::EndTime),
    ] {
        let [base, baseline, difference] = compared.metric(metric, None);
        let _ = writeln!(
            s,
            "| {label} | {} | {} | {} |",
            with_n(base),
            with_n(baseline),
            with_n(difference)
        );
    }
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
            let [base, baseline, difference] = compared.metric(metric, Some(i));
            let _ = writeln!(
                s,
                "| {label} | {} | {} | {} |",
                with_n(base),
                with_n(baseline),
                with_n(difference)
            );
        }
    }
    let kc = spec.kc.clone().unwrap_or_default();
    let _ = writeln!(
        s,
        "\nConstraints: kc = {:?}, barriers kb = {:?}. The representative path is member {representative} \
         (noise seed {}), the one whose finite-time output index ({}) is the median over the paths; \
         on it the finite-time law has control effort index {} and ended as `{}`.\n",
        kc,
        spec.controller.kb,
        sim::member_seed(args.seed, representative as u64),
        digits(median_index),
        digits(representative_summary.control_effort_index),
        representative_summary
            .ended_at
            .as_ref()
            .map_or("completed", |e| e.reason.as_str()),
    );
    for (file, caption) in figures {
        let _ = writeln!(s, "**{caption}.**\n\n![{caption}](figures/{file})\n");
    }
    Ok(s)
}

/// The scheme of a spec as its JSON name.
fn scheme_name(spec: &Spec) -> String {
    serde_json::to_value(spec.input.sim.scheme)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

/// How the discretisation errors are estimated, in one paragraph.
fn method_paragraph() -> &'static str {
    "The limit dt -> 0 of each column is the Richardson extrapolation M_L + (M_L - M_{L-1}) / \
     (2^p - 1) with the order p = log2(|M_{L-2} - M_{L-1}| / |M_{L-1} - M_L|) observed on the \
     three finest levels (SPEC 6.3); where no order can be observed (two levels, or changes \
     that do not shrink) the finest value stands in and the last change is added to the \
     errors. The error at dt is |M(dt) - limit| and the uncertainty given with the limit is \
     |M(finest) - limit|. The difference column is the paired difference of the level means \
     (same paths), extrapolated as it stands.\n"
}

/// Section 2: the convergence study behind the sampled-data model's errors.
pub(super) fn convergence_section(results: &Results, args: &ReproduceArgs) -> String {
    let study = &results.sampled_convergence;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### 2. Discretisation error of the sampled-data model\n\n\
         A convergence study (SPEC 6.3) of the preset for both laws: the first {} of the paired \
         paths at dt = {} ms and {} of it, with the control period held at {} ms and \
         every level on the same Brownian path (each coarse increment is the sum of the fine \
         ones, SPEC 6.1). Means over the paths at each level:\n",
        study.members(),
        ms(results.spec.dt),
        halvings(args.levels),
        ms(results.spec.numerics.control_dt),
    );
    s.push_str(&study.table(true));
    s.push('\n');
    s.push_str(method_paragraph());
    s.push('\n');
    s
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
pub(super) fn v1_section(
    example: &Example,
    results: &Results,
    verdicts: &Verdicts,
    args: &ReproduceArgs,
) -> Result<String, String> {
    let compared = Compared::of(&results.v1)?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### 3. The v1 discrete model (its indices depend on dt)\n\n\
         The model of the first version of this report, kept for continuity: preset `{}` with \
         `sim.scheme = euler_maruyama` and `sim.control_dt = sim.dt = {V1_DT}` (the loop of \
         SPEC 2.5: the law computed at every step from a state that carries Brownian motion). \
         Its indices have no limit as dt -> 0 (SPEC 6.1): the numbers below describe this \
         discretisation at dt = {} ms, not the controller. {} paired paths, seed {}.\n",
        example.preset,
        ms(V1_DT),
        results.v1.runs,
        args.seed,
    );
    let _ = writeln!(
        s,
        "| Index | Paper, proposed | Paper, existing [48] | Finite-time law | Baseline (beta = 1) | Paired difference | Paper's ordering, at this dt only |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---|");
    for (k, index) in Index::BOTH.into_iter().enumerate() {
        let [base, baseline, difference] = compared.metric(index.metric(), None);
        let (proposed, existing) = index.paper(example);
        let _ = writeln!(
            s,
            "| {} | {proposed:.4} | {existing:.4} | {} | {} | {} | {} |",
            index.label(),
            with_interval(base),
            with_interval(baseline),
            with_interval(difference),
            verdicts.v1[k].cell(index.paper_difference(example), Basis::AtOwnStep),
        );
    }
    let probability_of = |v: &VariantStatistics| probability(&v.p_barrier_crossed);
    let _ = writeln!(
        s,
        "\nBarrier crossed over the {} s: {} (finite-time), {} (beta = 1).\n",
        results.spec.t_end,
        probability_of(compared.base),
        probability_of(compared.baseline)
    );
    let refinement = &results.v1_convergence;
    let finest = refinement.dts().len() - 1;
    let moved = |index: Index| {
        let (change, ratio) = v1_movement(results, index);
        format!(
            "the finite-time {} moves by {} from dt = {} to {} ms, {:.1} times the half-width \
             of its interval above",
            index.name(),
            digits(change),
            ms(refinement.dts()[0]),
            ms(refinement.dts()[finest]),
            ratio
        )
    };
    let _ = writeln!(
        s,
        "The same model at smaller steps, on the first {} paths: Euler–Maruyama with the \
         continuous-time controller (`control_dt = 0`) is this loop bit for bit, and its levels \
         share one Brownian path (SPEC 6.1). Means over the paths: {}; {}. No limit or order \
         is given: there is none to estimate.\n",
        refinement.members(),
        moved(Index::Output),
        moved(Index::Effort),
    );
    s.push_str(&refinement.table(false));
    s.push('\n');
    Ok(s)
}

/// Section 4: the noise-free continuous-time limit of both laws.
pub(super) fn limit_section(
    example: &Example,
    results: &Results,
    verdicts: &Verdicts,
    args: &ReproduceArgs,
) -> String {
    let study = &results.limit;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### 4. The continuous-time deterministic limit\n\n\
         Preset `{}` without noise (`noise.intensity = 0`), with the continuous-time controller \
         (`control_dt = 0`: the law is part of the right-hand side, evaluated at every rk4 \
         stage), at dt = {} ms and {} of it. One run per level and law; no interval, \
         only the discretisation error.\n",
        example.preset,
        ms(args.limit_dt),
        halvings(args.limit_levels),
    );
    s.push_str(&study.table(true));
    s.push('\n');
    if let Some((output, effort)) = example.spec_limit {
        let base = |index| study.of_base(index);
        let _ = writeln!(
            s,
            "SPEC 6.2 states the finite-time law's limits as output index {output} and control \
             effort {effort}; here {} and {}.\n",
            base(Index::Output).limit_with_uncertainty(),
            base(Index::Effort).limit_with_uncertainty(),
        );
    }
    for (k, index) in Index::BOTH.into_iter().enumerate() {
        let difference = study.of_difference(index);
        let _ = writeln!(
            s,
            "- {}: difference of the limits {}: the paper's ordering {}.",
            index.label(),
            difference.limit_with_uncertainty(),
            verdicts.limit[k].cell(index.paper_difference(example), Basis::Deterministic),
        );
    }
    s.push('\n');
    s
}

/// Section 5: the crossing probability against the noise intensity.
pub(super) fn crossing_section(results: &Results, figure: &str) -> String {
    let sweep = &results.crossing;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### 5. Barrier crossings against noise intensity\n\n\
         The probability that the finite-time law's run ends with a barrier crossed \
         (\\|z_i\\| >= kb_i) by t = {} s (the preset cut at that horizon, before the fault \
         onset at 10 s), over {} paths per cell (seed {}), with 95% Wilson intervals: the v1 \
         model and the sampled-data model, each at dt = {} ms and dt = {} ms. The sampled-data \
         model keeps its control period of 1 ms at both steps, so its barriers are checked at \
         the same instants and its two columns run on the same Brownian paths; the v1 model \
         computes the law, and checks the barriers, at every step, and its two columns are \
         different draws. \"dt -> dt/{}\" says whether the fine step's interval lies wholly \
         below or above the coarse one's (a conservative test).\n",
        sweep.horizon,
        sweep.runs,
        seed_of(results),
        ms(sweep.coarse_dt),
        ms(sweep.fine_dt),
        crossing::REFINEMENT,
    );
    s.push_str(&sweep.table());
    let _ = writeln!(
        s,
        "\n**Barrier-crossing probability by t = {} s against noise intensity.**\n\n\
         ![Barrier-crossing probability against noise intensity](figures/{figure})\n",
        sweep.horizon
    );
    s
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
) -> Result<String, String> {
    let verdicts = results.verdicts(example)?;
    let sampled = Compared::of(&results.sampled)?;
    let v1 = Compared::of(&results.v1)?;
    let convergence = &results.sampled_convergence;
    let (proposed, existing) = (example.paper_proposed, example.paper_existing);
    let mut s = format!(
        "- **{}** ({} of the paper: output index {:.4} proposed vs {:.4} existing, control \
         effort {:.4} vs {:.4}).\n",
        example.title, example.table, proposed.0, existing.0, proposed.1, existing.1
    );

    let _ = write!(
        s,
        "  - *Converged sampled-data model* (the preset; {} paired paths; discretisation \
         errors at dt = {} ms from {} paths):",
        results.sampled.runs,
        ms(results.spec.dt),
        convergence.members()
    );
    for (k, index) in Index::BOTH.into_iter().enumerate() {
        let [base, baseline, difference] = sampled.metric(index.metric(), None);
        let error = |d: Discretisation, e: Option<Estimate>| {
            d.relative_error_at_dt() * Estimate::mean_or_nan(e).abs()
        };
        let difference_error = convergence.of_difference(index);
        let _ = write!(
            s,
            " {} {} (finite-time) vs {} (beta = 1); paired difference {} ± {} \
             ({}): the paper's ordering **{}** ({}).",
            capitalise(index.name()),
            with_error(base, error(convergence.of_base(index), base)),
            with_error(baseline, error(convergence.of_baseline(index), baseline)),
            with_interval(difference),
            significant(difference_error.error_at_dt(), 2),
            difference_error.method(),
            verdicts.sampled[k].word(),
            verdicts.sampled[k].reason(Basis::Converged),
        );
    }
    let crossed = |v: &VariantStatistics| probability(&v.p_barrier_crossed);
    let violated = |v: &VariantStatistics| probability(&v.p_state_violation);
    let _ = writeln!(
        s,
        " Over the {} s: barrier crossed {} and {}, state violation {} and {}.",
        results.spec.t_end,
        crossed(sampled.base),
        crossed(sampled.baseline),
        violated(sampled.base),
        violated(sampled.baseline),
    );

    let _ = write!(
        s,
        "  - *Continuous-time deterministic limit* (no noise, the law in the right-hand side, \
         rk4 from dt = {} ms):",
        ms(args.limit_dt)
    );
    for (k, index) in Index::BOTH.into_iter().enumerate() {
        let (base, baseline, difference) = (
            results.limit.of_base(index),
            results.limit.of_baseline(index),
            results.limit.of_difference(index),
        );
        let _ = write!(
            s,
            " {} {} vs {}, difference {}: **{}** ({}).",
            capitalise(index.name()),
            base.limit_with_uncertainty(),
            baseline.limit_with_uncertainty(),
            difference.limit_with_uncertainty(),
            verdicts.limit[k].word(),
            verdicts.limit[k].reason(Basis::Deterministic),
        );
    }
    s.push('\n');

    let refinement = &results.v1_convergence;
    let finest = refinement.dts().len() - 1;
    let _ = write!(
        s,
        "  - *v1 discrete model* (Euler–Maruyama, the law at every step of {} ms; {} paths):",
        ms(V1_DT),
        results.v1.runs
    );
    for (k, index) in Index::BOTH.into_iter().enumerate() {
        let [_, _, difference] = v1.metric(index.metric(), None);
        let base = refinement.of_base(index);
        let levels = refinement.of_difference(index);
        let _ = write!(
            s,
            " {} difference {} (ordering {} at this dt); on {} paths the finite-time {} is {} at \
             dt = {} ms and {} at dt = {} ms, the difference {} and {}.",
            capitalise(index.name()),
            with_interval(difference),
            verdicts.v1[k].word(),
            refinement.members(),
            index.name(),
            digits(base.values[0]),
            ms(refinement.dts()[0]),
            digits(base.values[finest]),
            ms(refinement.dts()[finest]),
            digits(levels.values[0]),
            digits(levels.values[finest]),
        );
    }
    let ratio = |index| v1_movement(results, index).1;
    let _ = writeln!(
        s,
        " From dt = {} to {} ms the finite-time output and control effort indices move by {:.1} \
         and {:.1} times the half-widths of their intervals; the model has no limit (SPEC 6.1), \
         so its orderings are statements about dt = {} ms.",
        ms(refinement.dts()[0]),
        ms(refinement.dts()[finest]),
        ratio(Index::Output),
        ratio(Index::Effort),
        ms(V1_DT),
    );

    let sweep = &results.crossing;
    let _ = write!(
        s,
        "  - *Barrier crossings by t = {} s* (finite-time law, {} paths per cell, intensities \
         {:?}):",
        sweep.horizon, sweep.runs, example.intensities
    );
    for model in [crossing::COLUMNS[0].0, crossing::COLUMNS[2].0] {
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
        let _ = write!(
            s,
            " the {} model's probability changes from dt = {} ms to {} ms at {};",
            model.short(),
            ms(sweep.coarse_dt),
            ms(sweep.fine_dt),
            if moved.is_empty() {
                "no intensity (every pair of intervals overlaps)".to_string()
            } else {
                format!("intensity {}", moved.join(", "))
            }
        );
    }
    // The intensity where the v1 model moves most, with all four numbers.
    if let Some(row) = sweep.rows.iter().max_by(|a, b| {
        let change = |r: &CrossingRow| {
            (r.p_barrier_crossed[0].p.unwrap_or(0.0) - r.p_barrier_crossed[1].p.unwrap_or(0.0))
                .abs()
        };
        change(a).total_cmp(&change(b))
    }) {
        let p: Vec<String> = row.p_barrier_crossed.iter().map(probability).collect();
        let _ = write!(
            s,
            " at intensity {}: v1 {} and {}, sampled-data {} and {}.",
            row.intensity, p[0], p[1], p[2], p[3]
        );
    }
    s.push('\n');
    // At equal control effort (section 6 of each example).
    let _ = writeln!(s, "  - Equal effort: {}", results.equal_effort.sentence());
    Ok(s)
}

fn capitalise(text: &str) -> String {
    let mut chars = text.chars();
    chars
        .next()
        .map_or_else(String::new, |c| c.to_uppercase().chain(chars).collect())
}

/// What the numbers support, over both examples: each ordering stated only where it holds.
pub(super) fn conclusions(examples: &[(&Example, Results, String)]) -> Result<String, String> {
    let mut s = String::from("What the numbers support:\n\n");
    for (k, index) in Index::BOTH.into_iter().enumerate() {
        for (label, basis, pick) in [
            (
                "the converged sampled-data model",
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
            let mut parts = Vec::new();
            // The same claim for every example where the ordering holds (or is reversed).
            for (list, verdict) in [(&holds, Verdict::Holds), (&reversed, Verdict::Reversed)] {
                let Some((_, claim)) = list.first() else {
                    continue;
                };
                let names: Vec<&str> = list.iter().map(|(name, _)| *name).collect();
                let prefix = if verdict == Verdict::Reversed {
                    "the paper's ordering is reversed: "
                } else {
                    ""
                };
                parts.push(format!(
                    "{prefix}{claim} in {} ({})",
                    names.join(" and "),
                    verdict.reason(basis)
                ));
            }
            if !unresolved.is_empty() {
                parts.push(format!(
                    "the ordering of the {} is not resolved in {}",
                    index.name(),
                    unresolved.join(" and ")
                ));
            }
            let _ = writeln!(s, "- In {label}, {}.", parts.join("; "));
        }
    }
    // Whether the output-index advantage survives when beta = 1 may spend as much effort.
    let equal: Vec<String> = examples
        .iter()
        .map(|(example, results, _)| {
            format!("{}: {}", example.short, results.equal_effort.sentence())
        })
        .collect();
    let _ = writeln!(
        s,
        "- At equal control effort (section 6 of each example), on the same paths: {}",
        equal.join(" ")
    );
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
    let _ = writeln!(
        s,
        "- The v1 model's orderings are stated at its own dt only. From dt = 1 ms to the \
         finest step of section 3 its finite-time output and control effort indices move by \
         {} half-widths of their 95% intervals, and its barrier-crossing probability changes \
         from dt = {} ms to {} ms at {} intensities, the sampled-data model's at {} \
         (section 5).",
        examples
            .iter()
            .map(|(example, results, _)| format!(
                "{:.1} and {:.1} ({})",
                v1_movement(results, Index::Output).1,
                v1_movement(results, Index::Effort).1,
                example.short
            ))
            .collect::<Vec<_>>()
            .join(" and "),
        examples
            .first()
            .map_or(String::new(), |(_, r, _)| ms(r.crossing.coarse_dt)),
        examples
            .first()
            .map_or(String::new(), |(_, r, _)| ms(r.crossing.fine_dt)),
        moved(Model::V1),
        moved(Model::SampledData)
    );
    let ratios: Vec<String> = examples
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
        .collect::<Result<_, String>>()?;
    let _ = writeln!(
        s,
        "- The magnitudes are not the paper's: the finite-time law's output and control effort \
         indices in the sampled-data model are, against the paper's proposed method, {}. With \
         the interpretations below (x(0) = (0, 0) instead of the infeasible printed (0.5, 0.5), \
         reduced noise in Example 1, assumed robot parameters in Example 2) that is expected; \
         the paper's numbers come from one realisation under conditions it does not fully \
         state.\n",
        ratios.join("; ")
    );
    Ok(s)
}

pub(super) fn document(args: &ReproduceArgs, examples: &[(&Example, Results, String)]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Reproduction of the paper's Tables 1 and 2 and Figures 2-11\n\n\
         Generated by `{}`; running it again rewrites this file, the figures and the statistics \
         files under `figures/` identically (the numbers do not depend on the number of \
         threads). Do not edit by hand.\n\n\
         The paper reports one realisation of each example and compares the proposed finite-time \
         law with the method of [48] in Tables 1 and 2. Its systems are stochastic, so a single \
         run says little; here every comparison is over paired Brownian paths: member k of both \
         laws uses the noise seed derived from the ensemble seed and k (SPEC 5.5), so the \
         difference between the laws is measured path by path. The method of [48] is not given in \
         the paper; the baseline is the same law with beta = 1, which removes the finite-time power \
         (SPEC 2.4).\n\n\
         Each example is computed in three models, because a number means little without its \
         step-size error:\n\n\
         1. **The converged sampled-data model** (the presets): the controller sampled every 1 ms \
            and held, the plant integrated by rk4 at dt = 1 ms (SPEC 6.1, 6.2). A convergence \
            study on the same paths gives the discretisation error of every index and of the \
            paired difference; a finding about the two laws holds only when the difference's \
            95% interval clears 0 by more than that error. Figures 2-11 show this model.\n\
         2. **The v1 discrete model** of the first version of this report: Euler–Maruyama with \
            the law at every step of 1 ms. Its indices have no limit as dt -> 0 (SPEC 6.1); it is \
            kept, clearly labelled, for continuity.\n\
         3. **The continuous-time deterministic limit**: no noise, the law evaluated in the \
            right-hand side, rk4 at small dt with a convergence study.\n\n\
         A study of the barrier-crossing probability against the noise intensity, at two step \
         sizes, shows which part of the v1 model's behaviour is numerical.\n",
        args.command()
    );
    s.push_str("## Findings\n\n");
    let mut failed = Vec::new();
    for (example, results, _) in examples {
        match findings(example, results, args) {
            Ok(text) => s.push_str(&text),
            Err(e) => failed.push(e),
        }
    }
    s.push('\n');
    match conclusions(examples) {
        Ok(text) => s.push_str(&text),
        Err(e) => failed.push(e),
    }
    for problem in failed {
        let _ = writeln!(s, "(A finding could not be computed: {problem}.)\n");
    }
    s.push_str(&interpretations(examples));
    s.push('\n');
    for (_, _, section) in examples {
        s.push_str(section);
    }
    s.push_str(STATISTICS_NOTES);
    s
}

/// The interpretations, with the crossing probability that justifies Example 1's noise.
fn interpretations(examples: &[(&Example, Results, String)]) -> String {
    // The sampled-data model's crossing probability at Example 1's highest intensity.
    let crossing = examples
        .iter()
        .find(|(e, _, _)| e.preset == "example1")
        .and_then(|(_, r, _)| r.crossing.rows.last().map(|row| (r.crossing.horizon, row)))
        .map_or_else(
            || "often".to_string(),
            |(horizon, row)| {
                format!(
                    "by t = {horizon} s with probability {} (sampled-data model, section 5 of \
                     Example 1)",
                    probability(&row.p_barrier_crossed[2])
                )
            },
        );
    INTERPRETATIONS.replace("{crossing}", &crossing)
}

const INTERPRETATIONS: &str = "## The interpretations these numbers depend on

Every choice below changes the numbers; each is SPEC section 4 (or 2) as implemented.

1. **Hysteresis (SPEC 4.1).** Eq. (6) is taken with the |dv/dt| factor of Su et al. (2000):
   d rho/dt = alpha |dv/dt| (c v - rho) + B1 dv/dt, updated exactly from one control value to
   the next; rho(0) = 0 and v_prev = 0 just before t = 0. Before the fault onset (t < 10 s) u = v,
   as eq. (83)/(91) print; from t = 10 s, u = (0.2 + 0.8 exp(-0.2 t)) rho(v) + cos(x1)^2 x2.
2. **Network inputs (SPEC 4.2).** Z_1 = (x1, y_d) and Z_2 = (x1, x2, theta1), which match the
   printed node counts 49 = 7^2 and 343 = 7^3 (the printed Z_1 has three entries).
3. **Initial state (SPEC 4.3).** The printed x(0) = (0.5, 0.5) puts z_2(0) = 4.12 outside
   kb_2 = 1.74, where the barrier function is undefined; both examples start at x(0) = (0, 0),
   theta(0) = 0. The paper's transient from (0.5, 0.5) is therefore not reproduced.
4. **Noise (SPEC 4.4, 2.1).** One scalar Brownian motion w drives both channels, with increments
   of variance dt. Example 1 runs at noise intensity 0.1: at intensity 1 the diffusion of
   eq. (82) drives z_2 across its barrier {crossing}.
   Example 2 runs at intensity 1; its diffusion already carries the factor 0.1 of eq. (90).
5. **Robot parameters (SPEC 4.5, 2.1).** Eq. (89)/(90) give no values and differ from each other;
   the plant is f2 = (u - d x2 - m g l cos(x1)) / I with I = (4/3) m l^2, m = 1 kg, l = 0.25 m,
   g = 9.8 m/s^2, d = 0, and diffusion (0.1 sin(x1^2), 0.1 x2 cos(x1)). Table 2's magnitudes are
   therefore not expected to match; the ordering is what is tested.
6. **Metrics (SPEC 4.6, 2.6).** Output Index = sum over samples of (y - y_d)^2 and Control Effort
   Index = sum of u^2, over every sample at 0.01 s from t = 0 to t = 50 s inclusive (5001
   samples), not integrals.
7. **Time stepping (SPEC 2.5, 6.1, 6.2).** The sampled-data model holds the controller's output
   (zero-order hold) over each control period of 1 ms and integrates the plant by rk4 at
   dt = 1 ms with the Brownian increment of the step added (strong order 0.5, a small error
   constant); the v1 model computes the law at every Euler–Maruyama step; the deterministic
   limit has the law in the right-hand side.
8. **Baseline (SPEC 2.4).** [48] is not specified; the baseline is the same controller, networks
   and adaptive laws with beta = 1.
9. **Constraints.** kc = (1.5, 2) for Example 1 and (1.5, 1.5) for Example 2 as printed, with the
   paper's kb = (1.1, 1.74). A state violation is recorded and the run goes on
   (`on_state_violation = record`); the paper's kb1 = 1.1 exceeds kc1 - max|y_d| (a warning of
   SPEC 2.7), so the theory does not by itself guarantee |x1| < kc1.
";

const STATISTICS_NOTES: &str = "## How the statistics are computed

- Mean and 95% Student-t interval over the paths; the paired difference is the same over the
  per-path differences (finite-time minus beta = 1), so a common-noise effect cancels.
- Probabilities carry 95% Wilson score intervals.
- A path that ends early (barrier crossed or diverged) is counted, not dropped: its metrics are
  the sums over the samples it has, its end time is recorded, and it counts in the probabilities.
  Settling time and first violation exist only on the paths that settle or violate (n says how many).
- Discretisation errors come from convergence studies (SPEC 6.3) on the first paths of the
  ensemble, every level on the same Brownian path: Richardson extrapolation with the order
  observed on the three finest levels. The error of a mean over the convergence study's paths
  is applied, relative, to the mean over all paths; the error of a paired difference is that of
  the difference of the level means. It is an estimate of the step-size bias, not a bound, and
  it carries sampling noise of its own.
- A verdict on the paper's ordering is **holds** when the paired difference's 95% interval
  excludes 0 on the paper's side by more than the difference's discretisation error,
  **reversed** when it does so on the other side, and **not resolved** otherwise (the interval
  contains 0, or clears it by less than the error). The v1 model has no limit, so its verdicts
  are at its own dt only.
- The bands are per-sample 5%, 50% and 95% quantiles (linear between order statistics) over the
  paths still running at that sample, on a grid of at most 1001 of the samples.
- The full statistics (without bands) are in `figures/example1-statistics.json` and
  `figures/example2-statistics.json` (the sampled-data model), `figures/*-v1-statistics.json`
  (the v1 model) and `figures/*-studies.json` (the convergence studies and the crossing study).

## Speed

A 1,000-member `example1` ensemble of the v1 model (50 s at dt = 0.001 s, 50,001 Euler–Maruyama
steps per member, no comparison) is timed with the release build; `BACKSTEP_THREADS` sets the
worker threads:

    cargo build --release
    time BACKSTEP_THREADS=1 target/release/backstep simulate --preset example1 --set sim.scheme=euler_maruyama --set ensemble='{\"runs\":1000,\"seed\":7}' > /dev/null
    time BACKSTEP_THREADS=2 target/release/backstep simulate --preset example1 --set sim.scheme=euler_maruyama --set ensemble='{\"runs\":1000,\"seed\":7}' > /dev/null

Measured on the project's 2-core development machine (Intel Xeon, 2 vCPUs): the 1,000
members take 14.1 s of CPU on 1 or 2 threads, so they scale linearly (peak memory 26 MB).
With nothing else running that is 14.5 s on 1 thread and 7.3 s on 2. With other compiler jobs
on both cores (load average 7.4-7.9) the 2-thread run took 30.4 s for 14.05 s of CPU. The
statistics are byte-for-byte the same for 1 and 2 threads (only `wall_ms` differs).
";
