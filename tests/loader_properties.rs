//! Property tests of the loaders: arbitrary bytes and arbitrary mutations of valid MDP,
//! demonstration and model files either load into something that passes validation or are
//! refused with an error; never a panic, and never an allocation the file's size does not
//! justify (declared sizes are checked against the content before anything is allocated).

use proptest::prelude::*;
use rand::SeedableRng;
use rcal::algorithms::{FittedModel, Task};
use rcal::data::{Demonstrations, parse_demos, to_jsonl};
use rcal::mdp::{SparseMdp, format, random::random_sparse};
use rcal::registry::build;

fn small_mdp() -> SparseMdp {
    random_sparse(6, 2, 2, 0.9, 3).unwrap()
}

fn valid_mdp_text() -> String {
    format::to_string(&small_mdp())
}

fn valid_demos_text() -> String {
    let mdp = small_mdp();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let pi = rcal::policy::UniformPolicy { num_actions: 2 };
    to_jsonl(&rcal::data::sample_trajectories(
        &mdp, &pi, 2, 4, 0, &mut rng,
    ))
}

fn valid_model_text() -> String {
    let mdp = small_mdp();
    let demos_text = valid_demos_text();
    let demos = Demonstrations::new(parse_demos(&demos_text, 6, 2).unwrap(), Vec::new()).unwrap();
    let task = Task::new(&mdp);
    let apprentice = build("rcal", &serde_json::from_str(r#"{"rounds": 3}"#).unwrap()).unwrap();
    let mut rng = rcal::rng::seeded(0);
    apprentice
        .fit(&task, &demos, &mut rng)
        .unwrap()
        .to_json()
        .unwrap()
}

/// Tokens that stress a parser where a number or a size is expected.
const HOSTILE: &[&str] = &[
    "NaN",
    "1e400",
    "-1",
    "18446744073709551616",
    "1e18",
    "-0",
    "0",
    "1.5",
    "null",
    "[]",
    "{}",
    "\"x\"",
    "\u{feff}",
    "9007199254740993",
    "[[[[[[[[[[",
    "]]]]",
    ",",
    "\"\\ud800\"",
];

/// A mutation of `text`: replace, insert or delete a span, or put a hostile token in place of
/// a number.
fn mutate(text: &str, ops: &[(u8, usize, usize, usize)]) -> String {
    let mut s = text.as_bytes().to_vec();
    for &(op, at, len, token) in ops {
        if s.is_empty() {
            break;
        }
        let at = at % s.len();
        let end = (at + len % 8).min(s.len());
        let tok = HOSTILE[token % HOSTILE.len()].as_bytes();
        match op % 4 {
            0 => {
                s.splice(at..end, tok.iter().copied());
            }
            1 => {
                s.splice(at..at, tok.iter().copied());
            }
            2 => {
                s.drain(at..end);
            }
            _ => {
                // Replace the next number with the token.
                if let Some(p) = s[at..].iter().position(u8::is_ascii_digit) {
                    let start = at + p;
                    let stop = s[start..]
                        .iter()
                        .position(|b| {
                            !(b.is_ascii_digit() || *b == b'.' || *b == b'e' || *b == b'-')
                        })
                        .map_or(s.len(), |q| start + q);
                    s.splice(start..stop, tok.iter().copied());
                }
            }
        }
    }
    String::from_utf8_lossy(&s).into_owned()
}

/// What a loaded MDP must satisfy.
fn valid(m: &SparseMdp) {
    assert!(m.num_states() >= 1 && m.num_actions() >= 1);
    assert!((0.0..1.0).contains(&m.gamma()));
    assert!(m.rewards().iter().all(|r| r.is_finite()));
    assert_eq!(m.rewards().len(), m.num_states() * m.num_actions());
}

fn ops() -> impl Strategy<Value = Vec<(u8, usize, usize, usize)>> {
    prop::collection::vec(
        (any::<u8>(), any::<usize>(), any::<usize>(), any::<usize>()),
        1..6,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn mdp_files_load_valid_or_are_refused(bytes in prop::collection::vec(any::<u8>(), 0..256), ops in ops()) {
        if let Ok(m) = format::from_str(&String::from_utf8_lossy(&bytes)) {
            valid(&m);
        }
        if let Ok(m) = format::from_str(&mutate(&valid_mdp_text(), &ops)) {
            valid(&m);
        }
    }

    #[test]
    fn demonstration_files_load_valid_or_are_refused(bytes in prop::collection::vec(any::<u8>(), 0..256), ops in ops()) {
        for text in [String::from_utf8_lossy(&bytes).into_owned(), mutate(&valid_demos_text(), &ops)] {
            if let Ok(d) = parse_demos(&text, 6, 2) {
                prop_assert!(!d.is_empty());
                prop_assert!(d.iter().all(|t| t.state < 6 && t.action < 2 && t.next_state < 6));
            }
        }
    }

    #[test]
    fn model_files_load_valid_or_are_refused(bytes in prop::collection::vec(any::<u8>(), 0..256), ops in ops()) {
        let mdp = small_mdp();
        let task = Task::new(&mdp);
        for text in [String::from_utf8_lossy(&bytes).into_owned(), mutate(&valid_model_text(), &ops)] {
            if let Ok(model) = FittedModel::from_json(&text) {
                // A model that loads is checked against the task before it is used.
                if let Ok(policy) = model.policy(&task) {
                    prop_assert_eq!(policy.actions().len(), mdp.num_states());
                    prop_assert!(policy.actions().iter().all(|&a| a < mdp.num_actions()));
                }
            }
        }
    }
}

#[test]
fn the_valid_files_load() {
    valid(&format::from_str(&valid_mdp_text()).unwrap());
    assert_eq!(parse_demos(&valid_demos_text(), 6, 2).unwrap().len(), 8);
    let model = FittedModel::from_json(&valid_model_text()).unwrap();
    let mdp = small_mdp();
    assert_eq!(model.policy(&Task::new(&mdp)).unwrap().actions().len(), 6);
}
