//! Demonstration files: JSON Lines, one transition per line.
//!
//! ```text
//! {"trajectory": 0, "step": 0, "state": 12, "action": 1, "next_state": 40}
//! {"trajectory": 0, "step": 1, "state": 40, "action": 1, "next_state": 67}
//! ```
//!
//! Every line is an object with exactly these five non-negative integer fields. Blank lines are
//! skipped. Reading validates each line against the MDP's sizes and stops at the first problem
//! with an error naming the line (a line that does not parse, a state, action or next state out
//! of range); a file with no transition is an error. Nothing is returned from a bad file.

use std::fmt::Write as _;
use std::path::Path;

use serde::Deserialize;

use super::{DataError, Transition, check_transition};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Line {
    trajectory: usize,
    step: usize,
    state: usize,
    action: usize,
    next_state: usize,
}

/// Parse a demonstration file's text, validated against an MDP with these sizes.
pub fn parse_demos(
    text: &str,
    num_states: usize,
    num_actions: usize,
) -> Result<Vec<Transition>, DataError> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        if raw.trim().is_empty() {
            continue;
        }
        let shape = if line == 1 {
            crate::limits::json_shape(raw, "an object")
        } else {
            crate::limits::json_shape(raw.trim_start_matches('\u{feff}'), "an object").or_else(
                || {
                    raw.starts_with('\u{feff}')
                        .then(|| "a byte-order mark (U+FEFF) in the middle of the file".into())
                },
            )
        };
        if let Some(message) = shape {
            return Err(DataError::Parse { line, message });
        }
        if out.len() == crate::limits::MAX_TRANSITIONS {
            return Err(DataError::Parse {
                line,
                message: format!(
                    "more than {} transitions (the limit of a demonstration file)",
                    crate::limits::MAX_TRANSITIONS
                ),
            });
        }
        let l: Line = serde_json::from_str(raw).map_err(|e| DataError::Parse {
            line,
            message: json_message(&e),
        })?;
        let t = Transition {
            trajectory: l.trajectory,
            step: l.step,
            state: l.state,
            action: l.action,
            next_state: l.next_state,
        };
        check_transition(&t, num_states, num_actions, || format!("line {line}"))?;
        out.push(t);
    }
    if out.is_empty() {
        return Err(DataError::Empty(
            "the demonstration file (no transition in it)".into(),
        ));
    }
    Ok(out)
}

/// serde_json's message without its "at line 1 column N" (every line is parsed alone).
fn json_message(e: &serde_json::Error) -> String {
    let mut m = e.to_string();
    if let Some(at) = m.rfind(" at line ") {
        m.truncate(at);
    }
    format!("{m} (column {})", e.column())
}

/// Read a demonstration file, validated against an MDP with these sizes; errors name the file
/// and the line.
pub fn read_demos(
    path: impl AsRef<Path>,
    num_states: usize,
    num_actions: usize,
) -> Result<Vec<Transition>, DataError> {
    let path = path.as_ref();
    let text = crate::limits::read_text(path, crate::limits::MAX_FILE_BYTES)
        .map_err(|e| DataError::Io(e.into()))?;
    parse_demos(&text, num_states, num_actions).map_err(|e| DataError::InFile {
        path: path.display().to_string(),
        source: Box::new(e),
    })
}

/// The transitions as JSON Lines (one object per line, each line ending in `\n`).
pub fn to_jsonl(transitions: &[Transition]) -> String {
    let mut s = String::with_capacity(transitions.len() * 72);
    for t in transitions {
        let _ = writeln!(
            s,
            "{{\"trajectory\": {}, \"step\": {}, \"state\": {}, \"action\": {}, \"next_state\": {}}}",
            t.trajectory, t.step, t.state, t.action, t.next_state
        );
    }
    s
}

/// Write one transition as a line of a demonstration file (the format of [`to_jsonl`]).
pub fn write_transition(out: &mut dyn std::io::Write, t: &Transition) -> std::io::Result<()> {
    writeln!(
        out,
        "{{\"trajectory\": {}, \"step\": {}, \"state\": {}, \"action\": {}, \"next_state\": {}}}",
        t.trajectory, t.step, t.state, t.action, t.next_state
    )
}

/// Write the transitions to `path` as JSON Lines, safely ([`crate::outfile`]: a temporary file
/// renamed over a regular file only).
pub fn write_demos(path: impl AsRef<Path>, transitions: &[Transition]) -> Result<(), DataError> {
    crate::outfile::write_with(path, |w| {
        transitions.iter().try_for_each(|t| write_transition(w, t))
    })
    .map_err(|e| DataError::Io(e.into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(state: usize, action: usize, next_state: usize) -> Transition {
        Transition {
            trajectory: 3,
            step: 1,
            state,
            action,
            next_state,
        }
    }

    #[test]
    fn files_round_trip() {
        let d = vec![t(12, 1, 40), t(40, 4, 0)];
        let text = to_jsonl(&d);
        assert_eq!(
            text.lines().next().unwrap(),
            r#"{"trajectory": 3, "step": 1, "state": 12, "action": 1, "next_state": 40}"#
        );
        assert_eq!(parse_demos(&text, 41, 5).unwrap(), d);
        // blank lines are skipped
        let spaced = format!("\n{}\n   \n", text);
        assert_eq!(parse_demos(&spaced, 41, 5).unwrap(), d);
    }

    #[test]
    fn bad_lines_are_named() {
        let good = r#"{"trajectory": 0, "step": 0, "state": 1, "action": 1, "next_state": 2}"#;
        let cases = [
            (
                r#"{"trajectory": 0, "step": 0, "state": 9, "action": 1, "next_state": 2}"#,
                "line 2: state 9 is out of range (there are 3)",
            ),
            (
                r#"{"trajectory": 0, "step": 0, "state": 1, "action": 2, "next_state": 2}"#,
                "line 2: action 2 is out of range (there are 2)",
            ),
            (
                r#"{"trajectory": 0, "step": 0, "state": 1, "action": 1, "next_state": 3}"#,
                "line 2: next_state 3 is out of range (there are 3)",
            ),
            (
                r#"{"trajectory": 0, "step": 0, "state": 1, "action": 1}"#,
                "line 2: missing field `next_state` (column 53)",
            ),
            (
                r#"{"trajectory": 0, "step": 0, "state": -1, "action": 1, "next_state": 2}"#,
                "line 2: invalid value: integer `-1`, expected usize (column 40)",
            ),
            ("not json", "line 2: expected ident (column 2)"),
            ("[1, 2, 3]", "line 2: expected an object, found an array"),
            ("42", "line 2: expected an object, found a number"),
            ("\"x\"", "line 2: expected an object, found a string"),
            (
                "\u{feff}{}",
                "line 2: a byte-order mark (U+FEFF) in the middle of the file",
            ),
        ];
        for (bad, message) in cases {
            let text = format!("{good}\n{bad}\n{good}\n");
            assert_eq!(parse_demos(&text, 3, 2).unwrap_err().to_string(), message);
        }
        let e = parse_demos(&format!("{good}\n{good}, \"extra\": 1}}"), 3, 2).unwrap_err();
        assert!(e.to_string().starts_with("line 2: "), "{e}");
        let e = parse_demos(&good.replace("}", ", \"reward\": 1}"), 3, 2).unwrap_err();
        assert!(e.to_string().contains("unknown field `reward`"), "{e}");
        let e = parse_demos(&format!("\u{feff}{good}\n"), 3, 2).unwrap_err();
        assert_eq!(
            e.to_string(),
            "line 1: starts with a byte-order mark (U+FEFF): save the file as UTF-8 without a BOM"
        );
        assert_eq!(
            parse_demos("\n \n", 3, 2).unwrap_err().to_string(),
            "the demonstration file (no transition in it) is empty"
        );
    }
}
