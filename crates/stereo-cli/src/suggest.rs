//! The closest known name to a mistyped one, for "did you mean ...?" in error messages.

/// The candidate closest to `word`, or `None` when none is close. Names are compared
/// lower-cased with `_` and `-` removed, so OpenCV's camel case and the toolkit's snake case
/// meet (`blockSze` is one edit from `block_size`); a candidate is close when its edit
/// distance (Levenshtein) is at most a third of the word's length, and at least 2; of equally
/// close ones, the one that starts like the word.
pub fn closest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let w = fold(word);
    let limit = (w.chars().count() / 3).max(2);
    candidates
        .into_iter()
        .map(|c| {
            let f = fold(c);
            // Ties go to the longer common start (`numDisparity`: `num_disparities`, not
            // `min_disparity`).
            let prefix = w.chars().zip(f.chars()).take_while(|(a, b)| a == b).count();
            (strsim::levenshtein(&w, &f), std::cmp::Reverse(prefix), c)
        })
        .filter(|(d, _, _)| *d <= limit)
        .min_by_key(|(d, p, _)| (*d, *p))
        .map(|(_, _, c)| c)
}

/// `word` lower-cased, without `_` and `-`.
pub fn fold(word: &str) -> String {
    word.chars()
        .filter(|c| *c != '_' && *c != '-')
        .flat_map(char::to_lowercase)
        .collect()
}

/// For serde's `unknown field `x`, expected one of `a`, `b`` message (what
/// `#[serde(deny_unknown_fields)]` reports): the message followed by
/// `: did you mean `a`?` when one of the expected names is close; the message unchanged
/// otherwise.
pub fn with_field_hint(message: &str) -> String {
    let Some(rest) = message.split("unknown field `").nth(1) else {
        return message.to_owned();
    };
    let Some((field, after)) = rest.split_once('`') else {
        return message.to_owned();
    };
    let Some(expected) = after.split_once("expected").map(|(_, e)| e) else {
        return message.to_owned();
    };
    // The expected names are the back-quoted words up to the end of that line.
    let line = expected.lines().next().unwrap_or("");
    let names: Vec<&str> = line.split('`').skip(1).step_by(2).collect();
    match closest(field, names) {
        Some(best) => {
            let (first, tail) = message.split_once('\n').unwrap_or((message, ""));
            // toml puts the location first and the message on its own line: hint there.
            if first.contains("unknown field") || tail.is_empty() {
                format!(
                    "{}: did you mean `{best}`?{}",
                    first.trim_end(),
                    prefixed_tail(tail)
                )
            } else {
                format!("{}\ndid you mean `{best}`?", message.trim_end())
            }
        }
        None => message.to_owned(),
    }
}

fn prefixed_tail(tail: &str) -> String {
    if tail.is_empty() {
        String::new()
    } else {
        format!("\n{tail}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camel_case_typo_finds_the_snake_case_name() {
        let names = ["num_disparities", "block_size", "uniqueness_ratio"];
        assert_eq!(closest("blockSze", names), Some("block_size"));
        assert_eq!(closest("numDisparity", names), Some("num_disparities"));
        assert_eq!(closest("zzz", names), None);
    }

    #[test]
    fn serde_message_gets_a_hint() {
        let m = "unknown field `min_inlier`, expected one of `min_inliers`, `ratio`";
        assert_eq!(
            with_field_hint(m),
            "unknown field `min_inlier`, expected one of `min_inliers`, `ratio`: did you mean `min_inliers`?"
        );
        assert_eq!(with_field_hint("invalid type"), "invalid type");
        let far = "unknown field `qqqqqq`, expected `ratio`";
        assert_eq!(with_field_hint(far), far);
    }
}
