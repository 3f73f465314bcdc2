//! Numbers in words: how lengths, times and ratios are written in claims, captions and reports.

/// A length in m, written in mm or µm with three significant digits ("—" if not finite).
pub fn mm(m: f64) -> String {
    if !m.is_finite() {
        "—".into()
    } else if m * 1e3 >= 10.0 {
        format!("{:.1} mm", m * 1e3)
    } else if m * 1e3 >= 0.1 {
        format!("{:.3} mm", m * 1e3)
    } else {
        format!("{:.2} µm", m * 1e6)
    }
}

/// A number to three significant figures.
pub fn sig3(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let d = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.d$}")
}

/// A number to three significant figures without trailing zeros ("0.5", "0.25", "1.27").
pub fn short(v: f64) -> String {
    let s = sig3(v);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A time in s, or "never".
pub fn secs(t: Option<f64>) -> String {
    t.map(|t| format!("{t:.2} s"))
        .unwrap_or_else(|| "never".into())
}

/// a / b as "127×" or "1.5×".
pub fn ratio(a: f64, b: f64) -> String {
    let r = a / b;
    if r >= 10.0 {
        format!("{r:.0}×")
    } else {
        format!("{r:.1}×")
    }
}

/// The text with its first letter in upper case.
pub fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

/// Most characters of a user's text (a `--set`, a value) that a message repeats.
pub const CLIP_CHARS: usize = 120;

/// `s` as a message repeats it: whole when short, else its first [`CLIP_CHARS`] characters and
/// how many more there were (a `--set` of 100 000 values made a 500 kB message).
pub fn clip(s: &str) -> std::borrow::Cow<'_, str> {
    match s.char_indices().nth(CLIP_CHARS) {
        None => s.into(),
        Some((at, _)) => format!(
            "{}… ({} more characters)",
            &s[..at],
            s[at..].chars().count()
        )
        .into(),
    }
}

/// Levenshtein distance between two words, in characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let here = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(here + 1);
            prev = here;
        }
    }
    row[b.len()]
}

/// The one of `candidates` that `word` is most likely a typo of: the nearest by edit distance,
/// if it is within a third of the word's length (at least 1, at most 3) and nearer than any
/// other.
pub fn did_you_mean<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let limit = (word.chars().count() / 3).clamp(1, 3);
    let mut best: Option<(usize, &str)> = None;
    let mut tie = false;
    for c in candidates {
        let d = edit_distance(word, c);
        match best {
            Some((b, _)) if d > b => {}
            Some((b, _)) if d == b => tie = true,
            _ => {
                best = Some((d, c));
                tie = false;
            }
        }
    }
    match best {
        Some((d, c)) if d <= limit && d > 0 && !tie => Some(c),
        _ => None,
    }
}

/// " (did you mean `x`?)" when `word` looks like a typo of one of `candidates`, else nothing.
pub fn suggest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    did_you_mean(word, candidates)
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default()
}

/// A serde message about an unknown field or variant (``unknown field `x`, expected one of `a`,
/// `b` ``) with a "did you mean" added when the unknown name is a likely typo of one expected.
pub fn with_suggestion(message: &str) -> String {
    let Some(rest) = message
        .strip_prefix("unknown field `")
        .or_else(|| message.strip_prefix("unknown variant `"))
    else {
        return message.to_string();
    };
    let Some((word, expected)) = rest.split_once('`') else {
        return message.to_string();
    };
    let names: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
    format!("{message}{}", suggest(word, names))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_typo_gets_the_nearest_name_and_a_stranger_none() {
        let keys = ["duration_s", "control_period_s", "physics_dt_s"];
        assert_eq!(did_you_mean("durration_s", keys), Some("duration_s"));
        assert_eq!(did_you_mean("physics_dt", keys), Some("physics_dt_s"));
        assert_eq!(did_you_mean("colour", keys), None);
        assert_eq!(
            did_you_mean("kq", ["kp", "kd"]),
            None,
            "a tie names neither"
        );
        assert_eq!(did_you_mean("kpp", ["kp", "kd"]), Some("kp"));
        assert_eq!(
            with_suggestion(
                "unknown field `durration_s`, expected one of `duration_s`, `control_period_s`"
            ),
            "unknown field `durration_s`, expected one of `duration_s`, `control_period_s` (did you mean `duration_s`?)"
        );
        assert_eq!(
            with_suggestion(
                "unknown variant `cirle`, expected one of `joint_sines`, `circle`, `min_jerk`"
            ),
            "unknown variant `cirle`, expected one of `joint_sines`, `circle`, `min_jerk` (did you mean `circle`?)"
        );
        assert_eq!(
            with_suggestion("invalid type: string"),
            "invalid type: string"
        );
        assert_eq!(clip("short"), "short");
        let long = "x".repeat(1000);
        assert_eq!(
            clip(&long),
            format!("{}… (880 more characters)", "x".repeat(120))
        );
    }
}
