//! Monte Carlo ensembles and paired comparisons (SPEC 5.5).

use crate::cli::Format;
use crate::sim::Spec;

pub fn run_cli(_spec: &Spec, _format: Format) -> i32 {
    eprintln!("backstep: ensembles are not built yet");
    1
}
