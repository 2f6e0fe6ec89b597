//! docs/REPRODUCTION.md as data: [`Document`] holds every number of the report, formatted
//! as its cell (a mean with its interval and error, a probability with its Wilson interval),
//! and the template `reproduction.md.j2` holds the prose around them. The findings, the
//! conclusions over both examples, the interpretations, and per example the sampled-data
//! model, its discretisation error, the v1 model, the continuous-time limit, the crossing
//! study and the comparison at equal effort.

use minijinja::Environment;
use serde::Serialize;

use super::{probability, Example, ReportError, ReproduceArgs, Results};

mod sections;

use sections::{conclusions, findings};
pub(super) use sections::{example_section, ExampleFigures, Representative};

/// The template of the report (minijinja); `paragraph` joins a block's lines into one.
const TEMPLATE: &str = include_str!("reproduction.md.j2");

/// Everything docs/REPRODUCTION.md states, in the order it states it.
#[derive(Debug, Serialize)]
pub(super) struct Document<'a> {
    /// The command line that regenerates the report.
    command: String,
    /// Per example, where they could be computed.
    findings: Vec<Findings>,
    conclusions: Option<Conclusions>,
    /// Findings that could not be computed, with the reason.
    failures: Vec<String>,
    /// How often Example 1's diffusion at intensity 1 crosses a barrier (interpretation 4).
    crossing_at_full_noise: String,
    examples: Vec<&'a ExampleSection>,
}

/// A row of a table: its label and its cells.
#[derive(Debug, Serialize)]
struct Row {
    label: String,
    cells: Vec<String>,
}

/// One index of the paper's tables beside the paper's values and the verdict on its
/// ordering.
#[derive(Debug, Serialize)]
struct IndexRow {
    label: String,
    proposed: String,
    existing: String,
    base: String,
    baseline: String,
    difference: String,
    /// The difference's size against beta = 1's mean and what the paths resolve.
    size: String,
    verdict: String,
}

/// One example's sections.
#[derive(Debug, Serialize)]
pub(super) struct ExampleSection {
    title: String,
    sampled: SampledSection,
    convergence: ConvergenceSection,
    v1: V1Section,
    limit: LimitSection,
    crossing: CrossingSection,
    /// Section 6, the comparison at equal control effort, as its module writes it.
    equal_effort: String,
    /// Section 7, the baselines, as their module writes them.
    baselines: String,
    /// Section 8, the control period, as its module writes it.
    control_period: String,
    transient: String,
    gain_fronts: String,
}

#[derive(Debug, Serialize)]
struct SampledSection {
    preset: String,
    control_dt: String,
    scheme: String,
    dt: String,
    t_end: String,
    sample_dt: String,
    x0: String,
    intensity: String,
    runs: usize,
    seed: u64,
    dt_ms: String,
    members: usize,
    indices: Vec<IndexRow>,
    table: String,
    probabilities: Vec<Row>,
    metrics: Vec<Row>,
    kc: String,
    kb: String,
    representative: usize,
    noise_seed: u64,
    median_index: String,
    effort: String,
    ended: String,
    figures: Vec<FigureRef>,
}

#[derive(Debug, Serialize)]
struct FigureRef {
    file: String,
    caption: String,
}

#[derive(Debug, Serialize)]
struct ConvergenceSection {
    members: usize,
    dt_ms: String,
    halvings: String,
    control_ms: String,
    /// The levels' means, as the convergence study tabulates them.
    table: String,
}

#[derive(Debug, Serialize)]
struct V1Section {
    preset: String,
    dt: String,
    dt_ms: String,
    runs: usize,
    seed: u64,
    indices: Vec<IndexRow>,
    t_end: String,
    crossed_base: String,
    crossed_baseline: String,
    members: usize,
    moved: Vec<Movement>,
    table: String,
}

/// How far the v1 model's finite-time mean of an index moves under refinement.
#[derive(Debug, Serialize)]
struct Movement {
    name: String,
    change: String,
    from_ms: String,
    to_ms: String,
    half_widths: String,
}

#[derive(Debug, Serialize)]
struct LimitSection {
    preset: String,
    dt_ms: String,
    halvings: String,
    table: String,
    spec_limit: Option<SpecLimit>,
    differences: Vec<LimitDifference>,
}

/// SPEC 6.2's stated limits beside this run's.
#[derive(Debug, Serialize)]
struct SpecLimit {
    output: String,
    effort: String,
    output_here: String,
    effort_here: String,
}

#[derive(Debug, Serialize)]
struct LimitDifference {
    label: String,
    difference: String,
    size: String,
    verdict: String,
}

#[derive(Debug, Serialize)]
struct CrossingSection {
    horizon: String,
    runs: usize,
    seed: u64,
    coarse_ms: String,
    fine_ms: String,
    refinement: u32,
    table: String,
    figure: String,
}

/// One example's findings in the three models and the crossing study.
#[derive(Debug, Serialize)]
struct Findings {
    title: String,
    table: String,
    /// The paper's output and effort indices, proposed and existing.
    paper: [String; 4],
    sampled: SampledFindings,
    limit: Vec<LimitFinding>,
    limit_ms: String,
    v1: V1Findings,
    crossing: CrossingFindings,
    equal_effort: String,
    baselines: Vec<String>,
    control_period: String,
    transient: String,
}

#[derive(Debug, Serialize)]
struct SampledFindings {
    runs: usize,
    dt_ms: String,
    members: usize,
    indices: Vec<SampledFinding>,
    t_end: String,
    crossed: [String; 2],
    violated: [String; 2],
}

#[derive(Debug, Serialize)]
struct SampledFinding {
    name: String,
    base: String,
    baseline: String,
    difference: String,
    difference_error: String,
    method: String,
    size: String,
    verdict: String,
    reason: String,
}

#[derive(Debug, Serialize)]
struct LimitFinding {
    name: String,
    base: String,
    baseline: String,
    difference: String,
    size: String,
    verdict: String,
    reason: String,
}

#[derive(Debug, Serialize)]
struct V1Findings {
    dt_ms: String,
    runs: usize,
    indices: Vec<V1Finding>,
    first_ms: String,
    finest_ms: String,
    half_widths: [String; 2],
}

#[derive(Debug, Serialize)]
struct V1Finding {
    name: String,
    lower_name: String,
    difference: String,
    verdict: String,
    members: usize,
    first: String,
    finest: String,
    difference_first: String,
    difference_finest: String,
}

#[derive(Debug, Serialize)]
struct CrossingFindings {
    horizon: String,
    runs: usize,
    intensities: String,
    models: Vec<CrossingMove>,
    /// The intensity where the v1 model moves most, with its four probabilities.
    largest: Option<LargestMove>,
}

#[derive(Debug, Serialize)]
struct LargestMove {
    intensity: String,
    /// v1 at the coarse and the fine step, then the sampled-data model at both.
    p: Vec<String>,
}

#[derive(Debug, Serialize)]
struct CrossingMove {
    model: String,
    coarse_ms: String,
    fine_ms: String,
    /// "intensity 0.5 (falls), ..."; None when every pair of intervals overlaps.
    moved: Option<String>,
}

/// What the numbers support over both examples.
#[derive(Debug, Serialize)]
struct Conclusions {
    orderings: Vec<Ordering>,
    equal_effort: Vec<String>,
    v1_half_widths: Vec<String>,
    coarse_ms: String,
    fine_ms: String,
    v1_moved: String,
    sampled_moved: String,
    ratios: Vec<String>,
}

/// The paper's ordering of one index in one model over the examples: where it holds, where
/// it is reversed, where it is not resolved.
#[derive(Debug, Serialize)]
struct Ordering {
    model: String,
    holds: Option<Claim>,
    reversed: Option<Claim>,
    index: String,
    unresolved: Vec<String>,
}

#[derive(Debug, Serialize)]
struct Claim {
    claim: String,
    examples: String,
    reason: String,
}

impl<'a> Document<'a> {
    /// The report's data for `examples`; a finding that cannot be computed is named in
    /// `failures` and the rest of the report stands.
    pub(super) fn of(
        args: &ReproduceArgs,
        examples: &'a [(&Example, Results, ExampleSection)],
    ) -> Document<'a> {
        let mut failures = Vec::new();
        let mut all_findings = Vec::new();
        for (example, results, _) in examples {
            match findings(example, results, args) {
                Ok(found) => all_findings.push(found),
                Err(e) => failures.push(e.to_string()),
            }
        }
        let conclusions = conclusions(examples)
            .map_err(|e| failures.push(e.to_string()))
            .ok();
        Document {
            command: args.command(),
            findings: all_findings,
            conclusions,
            failures,
            crossing_at_full_noise: crossing_at_full_noise(examples),
            examples: examples.iter().map(|(_, _, section)| section).collect(),
        }
    }

    /// The text of docs/REPRODUCTION.md.
    pub(super) fn render(&self) -> Result<String, ReportError> {
        let mut environment = Environment::new();
        environment.set_syntax(
            minijinja::syntax::SyntaxConfig::builder()
                .trim_blocks(true)
                .lstrip_blocks(true)
                .keep_trailing_newline(true)
                .build()?,
        );
        environment.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
        environment.add_filter("paragraph", paragraph);
        environment.add_template("reproduction.md", TEMPLATE)?;
        Ok(environment
            .get_template("reproduction.md")?
            .render(minijinja::value::Serde(self))?)
    }
}

/// The lines of a block as one line ended by a newline, indented by `indent` spaces: each
/// line is trimmed, empty lines are dropped, and the others are joined by one space.
fn paragraph(text: String, indent: Option<usize>) -> String {
    let mut joined = " ".repeat(indent.unwrap_or(0));
    let lines = text.lines().map(str::trim).filter(|line| !line.is_empty());
    for (k, line) in lines.enumerate() {
        if k > 0 {
            joined.push(' ');
        }
        joined.push_str(line);
    }
    joined.push('\n');
    joined
}

/// The sampled-data model's crossing probability at Example 1's highest intensity.
fn crossing_at_full_noise(examples: &[(&Example, Results, ExampleSection)]) -> String {
    examples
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
        )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_paragraph_is_one_line_of_its_words() {
        let text = "\n  The limit of\n\n   each column\t\n is M.  \n".to_string();
        assert_eq!(
            paragraph(text.clone(), None),
            "The limit of each column is M.\n"
        );
        assert_eq!(
            paragraph(text, Some(2)),
            "  The limit of each column is M.\n"
        );
        assert_eq!(paragraph(String::new(), None), "\n");
    }

    /// The template parses, and with strict undefined values it names no field the
    /// document lacks: a document without examples renders its fixed parts and a failure.
    #[test]
    fn the_template_renders_a_document_without_examples() {
        let document = Document {
            command: "backstep reproduce --runs 2".into(),
            findings: Vec::new(),
            conclusions: None,
            failures: vec!["the statistics have no variant `beta1`".into()],
            crossing_at_full_noise: "often".into(),
            examples: Vec::new(),
        };
        let text = document.render().unwrap();
        assert!(text.starts_with(
            "# Reproduction of the paper's Tables 1 and 2 and Figures 2-11\n\nGenerated by \
             `backstep reproduce --runs 2`; running it again"
        ));
        assert!(text.contains(
            "\n## Findings\n\n\n(A finding could not be computed: the statistics have no \
             variant `beta1`.)\n\n## The interpretations"
        ));
        assert!(text.contains("drives z_2 across its barrier often.\n"));
        assert!(text.ends_with("(only `wall_ms` differs).\n"));
    }
}
