//! CSV output shared by the command line, the HTTP API and the study bands: numbers in
//! their shortest round-trip form, trajectories as a header and one row per sample.

use std::io::Write;

/// Writes columns as CSV: a header of names and one row per sample.
pub fn write_csv(
    out: &mut impl Write,
    names: &[String],
    columns: &[Vec<f64>],
) -> std::io::Result<()> {
    writeln!(out, "{}", names.join(","))?;
    let rows = columns.first().map_or(0, Vec::len);
    let mut line = String::new();
    for row in 0..rows {
        line.clear();
        for (k, column) in columns.iter().enumerate() {
            if k > 0 {
                line.push(',');
            }
            line.push_str(&format_number(column[row]));
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// Shortest round-trip representation of a number.
pub fn format_number(value: f64) -> String {
    if value == 0.0 {
        "0".into()
    } else if value.is_finite() {
        let magnitude = value.abs();
        if !(1e-5..1e16).contains(&magnitude) {
            format!("{value:e}")
        } else {
            format!("{value}")
        }
    } else {
        String::new()
    }
}
