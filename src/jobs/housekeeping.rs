//! Housekeeping of the data folder (SPEC 6.6): deleting a job with its trajectory,
//! retention (`gc`: deleting the jobs that ended before a cut-off) and keeping the database
//! compact afterwards: what a gc reports and how a retention reads. The SQL is in
//! `store::gc`.

use std::time::Duration;

/// What a gc did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
pub struct GcReport {
    /// Jobs deleted, each with its trajectory.
    pub deleted: u64,
    /// The database's size on disk before and after (bytes; the file and its WAL).
    pub bytes_before: u64,
    pub bytes_after: u64,
}

/// Parses a retention duration: a whole number and a unit, `s`, `m`, `h`, `d` or `w`
/// (`30d`, `12h`, `90m`). The error says what was wrong and what is expected.
pub fn parse_duration(text: &str) -> Result<Duration, String> {
    let text = text.trim();
    let expected = "a whole number followed by s, m, h, d or w (e.g. 30d, 12h, 90m)";
    let split = text
        .find(|c: char| !c.is_ascii_digit())
        .unwrap_or(text.len());
    let (number, unit) = text.split_at(split);
    if number.is_empty() {
        return Err(format!("`{text}` is not a duration: expected {expected}"));
    }
    let number: u64 = number
        .parse()
        .map_err(|_| format!("`{text}`: the number is too large"))?;
    let seconds = match unit {
        "s" => 1,
        "m" => 60,
        "h" => 3600,
        "d" => 86_400,
        "w" => 7 * 86_400,
        "" => return Err(format!("`{text}` has no unit: expected {expected}")),
        other => {
            return Err(format!(
                "`{text}`: unknown unit `{other}`: expected {expected}"
            ))
        }
    };
    let total = number
        .checked_mul(seconds)
        .filter(|&s| s <= 100 * 365 * 86_400)
        .ok_or_else(|| format!("`{text}` is longer than 100 years"))?;
    if total == 0 {
        return Err(format!(
            "`{text}` is zero: gc would delete every ended job; give a duration > 0"
        ));
    }
    Ok(Duration::from_secs(total))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_parse_with_their_units_and_bad_ones_say_why() {
        assert_eq!(parse_duration("30d"), Ok(Duration::from_secs(30 * 86_400)));
        assert_eq!(parse_duration("12h"), Ok(Duration::from_secs(12 * 3600)));
        assert_eq!(parse_duration("90m"), Ok(Duration::from_secs(90 * 60)));
        assert_eq!(parse_duration("45s"), Ok(Duration::from_secs(45)));
        assert_eq!(parse_duration("2w"), Ok(Duration::from_secs(14 * 86_400)));
        for bad in [
            "",
            "d",
            "30",
            "30x",
            "1.5d",
            "-3d",
            "0d",
            "99999999999999999999d",
            "999999w",
        ] {
            let error = parse_duration(bad).unwrap_err();
            assert!(error.contains('`'), "{bad:?}: {error}");
        }
        assert!(parse_duration("30x")
            .unwrap_err()
            .contains("unknown unit `x`"));
        assert!(parse_duration("30").unwrap_err().contains("no unit"));
    }
}
