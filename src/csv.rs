//! CSV output shared by the command line, the HTTP API and the study bands: numbers in
//! their shortest round-trip form, trajectories as a header and one row per sample, and
//! text fields (names a user chose) escaped by [`field`].

use std::borrow::Cow;
use std::io::Write;

/// A text field as CSV (RFC 4180) that a spreadsheet shows as text: a field starting with
/// `=`, `+`, `-`, `@`, a tab or a carriage return (which a spreadsheet would take for a
/// formula) gets a leading `'`; a field with a comma, a quote, a line break or a leading
/// `'` added is quoted, its quotes doubled. Plain names come back unchanged.
pub fn field(text: &str) -> Cow<'_, str> {
    let formula = text.starts_with(['=', '+', '-', '@', '\t', '\r']);
    let special = text.contains([',', '"', '\n', '\r']);
    if !formula && !special {
        return Cow::Borrowed(text);
    }
    let body = if formula {
        format!("'{text}")
    } else {
        text.to_string()
    };
    Cow::Owned(format!("\"{}\"", body.replace('"', "\"\"")))
}

/// Writes columns as CSV: a header of names and one row per sample.
pub fn write_csv(
    out: &mut impl Write,
    names: &[String],
    columns: &[Vec<f64>],
) -> std::io::Result<()> {
    let header: Vec<Cow<'_, str>> = names.iter().map(|name| field(name)).collect();
    writeln!(out, "{}", header.join(","))?;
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

#[cfg(test)]
mod tests {
    use super::field;

    #[test]
    fn fields_are_quoted_and_formulas_neutralised() {
        assert_eq!(field("base"), "base");
        assert_eq!(field("beta 1.0"), "beta 1.0");
        assert_eq!(field("a,b"), "\"a,b\"");
        assert_eq!(field("say \"hi\""), "\"say \"\"hi\"\"\"\"");
        assert_eq!(field("two\nlines"), "\"two\nlines\"");
        for formula in ["=1+1", "+1", "-1", "@SUM(A1)", "\tx", "\rx"] {
            let escaped = field(formula);
            assert!(escaped.starts_with("\"'"), "{formula:?} -> {escaped}");
            assert!(escaped.ends_with('"'));
        }
        assert_eq!(field("=HYPERLINK(\"x\")"), "\"'=HYPERLINK(\"\"x\"\")\"");
    }
}
