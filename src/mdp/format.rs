//! The JSON file format `rcal-mdp/1`: load and save a [`SparseMdp`].
//!
//! How a user brings a finite MDP without writing Rust, and how the built-in environments are
//! exported. A file is one JSON object:
//!
//! ```json
//! {
//!   "format": "rcal-mdp/1",
//!   "num_states": 3,
//!   "num_actions": 2,
//!   "gamma": 0.99,
//!   "rewards": [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
//!   "transitions": [
//!     [[[0, 0.5], [1, 0.5]], [[1, 1.0]]],
//!     [[[2, 1.0]],           [[0, 1.0]]],
//!     [[[2, 1.0]],           [[2, 1.0]]]
//!   ],
//!   "state_features": [[0.0], [1.0], [2.0]]
//! }
//! ```
//!
//! | field | value |
//! |---|---|
//! | `format` | the string `"rcal-mdp/1"` |
//! | `num_states` | `N_S`, an integer in `1..=u32::MAX` |
//! | `num_actions` | `N_A`, an integer `>= 1` |
//! | `gamma` | the discount, in `[0, 1)` |
//! | `rewards` | `N_S` lists of `N_A` numbers: `rewards[s][a] = R(s, a)` |
//! | `transitions` | `N_S` lists of `N_A` lists of `[next_state, probability]` pairs: the successors of `(s, a)` |
//! | `state_features` | optional: `N_S` lists of numbers, all of one length, what learners see of each state; absent (or `null`): the state index alone, as a one-element vector |
//!
//! # Reading rules
//! - Fields may come in any order. Unknown fields and fields given twice are rejected (a
//!   misspelt `state_features` would otherwise be silently replaced by the default).
//! - Numbers may be written as integers (`1` for `1.0`); a successor index must be an integer.
//! - Rejected, with an [`MdpError`] that names the state, the action and the field: an unknown
//!   `format`, a missing field, a list whose length disagrees with `num_states` or `num_actions`,
//!   a successor index out of range, a negative or non-finite probability, probabilities of one
//!   `(s, a)` that do not sum to 1 within [`PROBABILITY_TOLERANCE`](super::PROBABILITY_TOLERANCE)
//!   (they are kept as written, not renormalised), an `(s, a)` without successors,
//!   **duplicate successors of one `(s, a)`** (rejected, not merged: [`Duplicates::Reject`]),
//!   non-finite rewards or features, feature vectors of unequal length, `gamma` outside
//!   `[0, 1)`, and anything that is not JSON of this shape (the message then carries the JSON
//!   parser's line and column).
//! - Nothing is partially loaded: [`from_str`] returns a complete, validated [`SparseMdp`] or an
//!   error. No input makes it panic.
//!
//! Loading streams the transitions straight into a [`SparseMdpBuilder`], with no intermediate
//! nested vectors, whenever `format`, the sizes, `gamma` and `rewards` come before `transitions`
//! (as [`to_string`] writes them, and as any writer with sorted keys does); otherwise it parses
//! the text a second time for the transitions.
//!
//! # Writing
//! [`to_string`] and [`save`] write the fields in the order of the table, one state per line,
//! numbers in their shortest form that reads back to the same `f64`, and always write
//! `state_features`. Saving then loading gives an identical [`SparseMdp`], and the same MDP always
//! gives the same bytes. [`save`] writes a temporary file in the target's directory and renames
//! it, so a failed save never leaves a partial file behind.

use std::cell::{Cell, RefCell};
use std::fmt;
use std::path::Path;

use ndarray::Array2;
use serde::de::{self, DeserializeSeed, IgnoredAny, MapAccess, SeqAccess, Visitor};

use super::{Duplicates, MdpError, SparseMdp, SparseMdpBuilder};

/// The value of the `format` field.
pub const FORMAT: &str = "rcal-mdp/1";

const FIELDS: [&str; 7] = [
    "format",
    "num_states",
    "num_actions",
    "gamma",
    "rewards",
    "transitions",
    "state_features",
];

/// Parse an MDP file's text (see the [module docs](self) for the format and its rules).
pub fn from_str(text: &str) -> Result<SparseMdp, MdpError> {
    if text.starts_with('\u{feff}') {
        let m = crate::limits::json_shape(text, "an object").expect("a BOM is named");
        return Err(MdpError::Format(m));
    }
    let ctx = Ctx::default();
    let mut header = parse(text, &ctx, FileSeed { ctx: &ctx })?;
    if !header.format_seen {
        return Err(MdpError::MissingField("format"));
    }
    let builder = match std::mem::take(&mut header.transitions) {
        Transitions::Built(builder) => *builder,
        Transitions::Absent => {
            header.builder()?;
            return Err(MdpError::MissingField("transitions"));
        }
        Transitions::Skipped => {
            let mut builder = header.builder()?;
            let rewards = &header
                .rewards
                .as_ref()
                .expect("checked by builder()")
                .values;
            parse(
                text,
                &ctx,
                SecondPass {
                    ctx: &ctx,
                    builder: &mut builder,
                    rewards,
                },
            )?;
            builder
        }
    };
    let features = header.features()?;
    builder.finish(features)
}

/// Write an MDP in the `rcal-mdp/1` format (see the [module docs](self)).
pub fn to_string(mdp: &SparseMdp) -> String {
    let (ns, na) = (mdp.num_states(), mdp.num_actions());
    let mut out =
        String::with_capacity(64 + 26 * mdp.num_transitions() + 24 * mdp.num_pairs() + 24 * ns);
    let mut ints = itoa::Buffer::new();
    let mut floats = zmij::Buffer::new();
    out.push_str("{\n  \"format\": \"");
    out.push_str(FORMAT);
    out.push_str("\",\n  \"num_states\": ");
    out.push_str(ints.format(ns));
    out.push_str(",\n  \"num_actions\": ");
    out.push_str(ints.format(na));
    out.push_str(",\n  \"gamma\": ");
    out.push_str(floats.format_finite(mdp.gamma()));
    out.push_str(",\n  \"rewards\": [\n");
    for (s, row) in mdp.rewards().chunks(na).enumerate() {
        out.push_str("    [");
        for (a, &r) in row.iter().enumerate() {
            if a > 0 {
                out.push_str(", ");
            }
            out.push_str(floats.format_finite(r));
        }
        out.push_str(if s + 1 < ns { "],\n" } else { "]\n" });
    }
    out.push_str("  ],\n  \"transitions\": [\n");
    for s in 0..ns {
        out.push_str("    [");
        for a in 0..na {
            if a > 0 {
                out.push_str(", ");
            }
            out.push('[');
            let (next, prob) = mdp.row(s, a);
            for (k, (&n, &p)) in next.iter().zip(prob).enumerate() {
                if k > 0 {
                    out.push_str(", ");
                }
                out.push('[');
                out.push_str(ints.format(n));
                out.push_str(", ");
                out.push_str(floats.format_finite(p));
                out.push(']');
            }
            out.push(']');
        }
        out.push_str(if s + 1 < ns { "],\n" } else { "]\n" });
    }
    out.push_str("  ],\n  \"state_features\": [\n");
    for (s, row) in mdp.features().rows().into_iter().enumerate() {
        out.push_str("    [");
        for (i, &x) in row.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            out.push_str(floats.format_finite(x));
        }
        out.push_str(if s + 1 < ns { "],\n" } else { "]\n" });
    }
    out.push_str("  ]\n}\n");
    out
}

/// Read an MDP file. Errors name the file: [`MdpError::Io`] when it cannot be read,
/// [`MdpError::InFile`] when its content is rejected.
pub fn load(path: impl AsRef<Path>) -> Result<SparseMdp, MdpError> {
    let path = path.as_ref();
    let text = crate::limits::read_text(path, crate::limits::MAX_FILE_BYTES)
        .map_err(|e| MdpError::Io(e.into()))?;
    from_str(&text).map_err(|source| MdpError::InFile {
        path: path.display().to_string(),
        source: Box::new(source),
    })
}

/// Write an MDP file, atomically ([`crate::outfile`]): the text goes to a temporary file in the
/// same directory, which is then renamed over `path`, so a failed save leaves no partial file
/// (and any previous file intact); a `path` that is a link, a directory or a special file is
/// refused. Errors name `path`.
pub fn save(mdp: &SparseMdp, path: impl AsRef<Path>) -> Result<(), MdpError> {
    crate::outfile::write(path, to_string(mdp).as_bytes()).map_err(|e| MdpError::Io(e.into()))
}

// ---------------------------------------------------------------------------------------------
// Parsing.
//
// The visitors report a validation failure by storing the structured `MdpError` in the shared
// context and returning an opaque serde error; JSON errors (syntax, wrong types) come from
// serde_json and are prefixed with the location the visitors last recorded.

/// Where the parser is, for error messages.
#[derive(Debug, Clone, Copy, Default)]
enum Loc {
    #[default]
    Top,
    Field(&'static str),
    Reward(usize, usize),
    TransitionRow(usize),
    Pair(usize, usize),
    Feature(usize, usize),
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Loc::Top => Ok(()),
            Loc::Field(name) => write!(f, "field `{name}`"),
            Loc::Reward(s, a) => write!(f, "state {s}, action {a} (`rewards[{s}][{a}]`)"),
            Loc::TransitionRow(s) => write!(f, "state {s} (`transitions[{s}]`)"),
            Loc::Pair(s, a) => write!(f, "state {s}, action {a} (`transitions[{s}][{a}]`)"),
            Loc::Feature(s, i) => write!(f, "state {s} (`state_features[{s}][{i}]`)"),
        }
    }
}

#[derive(Default)]
struct Ctx {
    loc: Cell<Loc>,
    error: RefCell<Option<MdpError>>,
}

impl Ctx {
    #[inline]
    fn at(&self, loc: Loc) {
        self.loc.set(loc);
    }

    /// Record `e` (the first one wins) and return the serde error that unwinds the parse.
    fn fail<E: de::Error>(&self, e: MdpError) -> E {
        self.error.borrow_mut().get_or_insert(e);
        E::custom("invalid rcal-mdp file")
    }

    /// A [`MdpError::Parse`] at the current location.
    fn parse_error(&self, message: String) -> MdpError {
        MdpError::Parse {
            location: self.loc.get().to_string(),
            message,
        }
    }
}

/// Run one pass of the parser over `text`, mapping every failure to an [`MdpError`].
fn parse<'de, S: DeserializeSeed<'de>>(
    text: &'de str,
    ctx: &Ctx,
    seed: S,
) -> Result<S::Value, MdpError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let out = seed.deserialize(&mut de).and_then(|v| {
        ctx.at(Loc::Top);
        de.end().map(|()| v)
    });
    out.map_err(|e| {
        ctx.error
            .borrow_mut()
            .take()
            .unwrap_or_else(|| ctx.parse_error(e.to_string()))
    })
}

/// A list of lists of numbers, stored flat.
#[derive(Debug, Default)]
struct Table {
    values: Vec<f64>,
    /// `ends[r]`: the end of row `r` in `values`.
    ends: Vec<usize>,
}

impl Table {
    fn rows(&self) -> usize {
        self.ends.len()
    }
    fn row_len(&self, r: usize) -> usize {
        self.ends[r] - if r == 0 { 0 } else { self.ends[r - 1] }
    }
}

#[derive(Debug, Default)]
enum Transitions {
    #[default]
    Absent,
    /// Seen before the header was complete: parsed in a second pass.
    Skipped,
    Built(Box<SparseMdpBuilder>),
}

/// What the first pass collects.
#[derive(Debug, Default)]
struct Header {
    format_seen: bool,
    num_states: Option<usize>,
    num_actions: Option<usize>,
    gamma: Option<f64>,
    rewards: Option<Table>,
    features: Option<Table>,
    transitions: Transitions,
}

impl Header {
    /// Whether the transitions can be streamed into a builder now.
    fn ready(&self) -> bool {
        self.format_seen
            && self.num_states.is_some()
            && self.num_actions.is_some()
            && self.gamma.is_some()
            && self.rewards.is_some()
    }

    /// Check the sizes, `gamma` and the shape of `rewards`, and make the builder.
    fn builder(&self) -> Result<SparseMdpBuilder, MdpError> {
        let ns = self
            .num_states
            .ok_or(MdpError::MissingField("num_states"))?;
        let na = self
            .num_actions
            .ok_or(MdpError::MissingField("num_actions"))?;
        let gamma = self.gamma.ok_or(MdpError::MissingField("gamma"))?;
        let builder = SparseMdpBuilder::new(ns, na, gamma, Duplicates::Reject)?;
        let rewards = self
            .rewards
            .as_ref()
            .ok_or(MdpError::MissingField("rewards"))?;
        check_rows(rewards, "rewards", ns)?;
        if let Some(s) = (0..ns).find(|&s| rewards.row_len(s) != na) {
            return Err(MdpError::Shape {
                state: Some(s),
                field: format!("rewards[{s}]"),
                found: rewards.row_len(s),
                expected: na,
                size: "num_actions",
            });
        }
        Ok(builder)
    }

    /// Check the shape of `state_features` (after [`builder`](Self::builder) succeeded).
    fn features(&mut self) -> Result<Option<Array2<f64>>, MdpError> {
        let Some(table) = self.features.take() else {
            return Ok(None);
        };
        let ns = self.num_states.expect("checked by builder()");
        check_rows(&table, "state_features", ns)?;
        let dim = table.row_len(0);
        if let Some(s) = (1..ns).find(|&s| table.row_len(s) != dim) {
            return Err(MdpError::FeatureLength {
                state: s,
                found: table.row_len(s),
                expected: dim,
            });
        }
        Ok(Some(
            Array2::from_shape_vec((ns, dim), table.values).expect("shape checked"),
        ))
    }
}

fn check_rows(table: &Table, field: &str, num_states: usize) -> Result<(), MdpError> {
    if table.rows() == num_states {
        Ok(())
    } else {
        Err(MdpError::Shape {
            state: None,
            field: field.into(),
            found: table.rows(),
            expected: num_states,
            size: "num_states",
        })
    }
}

/// The whole file, first pass.
struct FileSeed<'c> {
    ctx: &'c Ctx,
}

impl<'de> DeserializeSeed<'de> for FileSeed<'_> {
    type Value = Header;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Header, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for FileSeed<'_> {
    type Value = Header;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON object in the rcal-mdp/1 format")
    }

    fn visit_map<M: MapAccess<'de>>(self, mut map: M) -> Result<Header, M::Error> {
        let ctx = self.ctx;
        let mut h = Header::default();
        let mut seen = [false; FIELDS.len()];
        loop {
            ctx.at(Loc::Top);
            let Some(key) = map.next_key::<String>()? else {
                break;
            };
            let Some(k) = FIELDS.iter().position(|f| *f == key) else {
                return Err(ctx.fail(MdpError::Parse {
                    location: format!("field `{key}`"),
                    message: format!(
                        "unknown field (the fields of {FORMAT} are {})",
                        FIELDS.join(", ")
                    ),
                }));
            };
            let field = FIELDS[k];
            ctx.at(Loc::Field(field));
            if std::mem::replace(&mut seen[k], true) {
                return Err(ctx.fail(ctx.parse_error("given twice".into())));
            }
            match field {
                "format" => {
                    let format: String = map.next_value()?;
                    if format != FORMAT {
                        return Err(ctx.fail(MdpError::UnknownFormat(format)));
                    }
                    h.format_seen = true;
                }
                "num_states" => h.num_states = Some(map.next_value()?),
                "num_actions" => h.num_actions = Some(map.next_value()?),
                "gamma" => h.gamma = Some(map.next_value()?),
                "rewards" => {
                    h.rewards = Some(map.next_value_seed(TableSeed {
                        ctx,
                        kind: TableKind::Rewards,
                    })?)
                }
                "state_features" => {
                    h.features = map.next_value_seed(OptionalTable(TableSeed {
                        ctx,
                        kind: TableKind::Features,
                    }))?
                }
                _ => {
                    // "transitions"
                    if h.ready() {
                        let mut builder = h.builder().map_err(|e| ctx.fail(e))?;
                        ctx.at(Loc::Field(field));
                        let rewards = &h.rewards.as_ref().expect("ready").values;
                        map.next_value_seed(TransitionsSeed {
                            ctx,
                            builder: &mut builder,
                            rewards,
                        })?;
                        h.transitions = Transitions::Built(Box::new(builder));
                    } else {
                        map.next_value::<IgnoredAny>()?;
                        h.transitions = Transitions::Skipped;
                    }
                }
            }
        }
        Ok(h)
    }
}

/// The second pass: only `transitions` (everything else was checked by the first).
struct SecondPass<'c, 'b> {
    ctx: &'c Ctx,
    builder: &'b mut SparseMdpBuilder,
    rewards: &'b [f64],
}

impl<'de> DeserializeSeed<'de> for SecondPass<'_, '_> {
    type Value = ();
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for SecondPass<'_, '_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON object in the rcal-mdp/1 format")
    }

    fn visit_map<M: MapAccess<'de>>(self, mut map: M) -> Result<(), M::Error> {
        while let Some(key) = map.next_key::<String>()? {
            if key == "transitions" {
                self.ctx.at(Loc::Field("transitions"));
                map.next_value_seed(TransitionsSeed {
                    ctx: self.ctx,
                    builder: &mut *self.builder,
                    rewards: self.rewards,
                })?;
            } else {
                map.next_value::<IgnoredAny>()?;
            }
        }
        Ok(())
    }
}

#[derive(Clone, Copy)]
enum TableKind {
    Rewards,
    Features,
}

impl TableKind {
    fn loc(self, row: usize, col: usize) -> Loc {
        match self {
            TableKind::Rewards => Loc::Reward(row, col),
            TableKind::Features => Loc::Feature(row, col),
        }
    }
}

/// `rewards` or `state_features`: a list of lists of numbers.
#[derive(Clone, Copy)]
struct TableSeed<'c> {
    ctx: &'c Ctx,
    kind: TableKind,
}

impl<'de> DeserializeSeed<'de> for TableSeed<'_> {
    type Value = Table;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Table, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for TableSeed<'_> {
    type Value = Table;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a list with one list of numbers per state")
    }

    fn visit_seq<S: SeqAccess<'de>>(self, mut seq: S) -> Result<Table, S::Error> {
        let mut table = Table::default();
        loop {
            let row = table.rows();
            self.ctx.at(self.kind.loc(row, 0));
            let seed = RowSeed {
                ctx: self.ctx,
                kind: self.kind,
                row,
                values: &mut table.values,
            };
            if seq.next_element_seed(seed)?.is_none() {
                return Ok(table);
            }
            table.ends.push(table.values.len());
        }
    }
}

/// `state_features` may be `null`.
struct OptionalTable<'c>(TableSeed<'c>);

impl<'de> DeserializeSeed<'de> for OptionalTable<'_> {
    type Value = Option<Table>;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Option<Table>, D::Error> {
        d.deserialize_option(self)
    }
}

impl<'de> Visitor<'de> for OptionalTable<'_> {
    type Value = Option<Table>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("null or a list with one list of numbers per state")
    }

    fn visit_none<E: de::Error>(self) -> Result<Option<Table>, E> {
        Ok(None)
    }

    fn visit_unit<E: de::Error>(self) -> Result<Option<Table>, E> {
        Ok(None)
    }

    fn visit_some<D: de::Deserializer<'de>>(self, d: D) -> Result<Option<Table>, D::Error> {
        self.0.deserialize(d).map(Some)
    }
}

/// One row of a [`TableSeed`], appended to `values`.
struct RowSeed<'c, 'v> {
    ctx: &'c Ctx,
    kind: TableKind,
    row: usize,
    values: &'v mut Vec<f64>,
}

impl<'de> DeserializeSeed<'de> for RowSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for RowSeed<'_, '_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a list of numbers")
    }

    fn visit_seq<S: SeqAccess<'de>>(self, mut seq: S) -> Result<(), S::Error> {
        let mut col = 0;
        loop {
            self.ctx.at(self.kind.loc(self.row, col));
            match seq.next_element::<f64>()? {
                Some(v) => self.values.push(v),
                None => return Ok(()),
            }
            col += 1;
        }
    }
}

/// `transitions`, streamed into the builder.
struct TransitionsSeed<'c, 'b> {
    ctx: &'c Ctx,
    builder: &'b mut SparseMdpBuilder,
    rewards: &'b [f64],
}

impl<'de> DeserializeSeed<'de> for TransitionsSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for TransitionsSeed<'_, '_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a list with one list of successor lists per state")
    }

    fn visit_seq<S: SeqAccess<'de>>(self, mut seq: S) -> Result<(), S::Error> {
        let ctx = self.ctx;
        let (ns, na) = self.builder.sizes();
        let mut buf = Vec::with_capacity(16);
        for state in 0..ns {
            ctx.at(Loc::TransitionRow(state));
            let seed = StateSeed {
                ctx,
                builder: &mut *self.builder,
                rewards: self.rewards,
                state,
                num_actions: na,
                buf: &mut buf,
            };
            if seq.next_element_seed(seed)?.is_none() {
                return Err(ctx.fail(MdpError::Shape {
                    state: None,
                    field: "transitions".into(),
                    found: state,
                    expected: ns,
                    size: "num_states",
                }));
            }
        }
        ctx.at(Loc::TransitionRow(ns));
        let extra = count_rest(&mut seq)?;
        if extra > 0 {
            return Err(ctx.fail(MdpError::Shape {
                state: None,
                field: "transitions".into(),
                found: ns + extra,
                expected: ns,
                size: "num_states",
            }));
        }
        Ok(())
    }
}

/// Skip and count the remaining elements of a list.
fn count_rest<'de, S: SeqAccess<'de>>(seq: &mut S) -> Result<usize, S::Error> {
    let mut n = 0;
    while seq.next_element::<IgnoredAny>()?.is_some() {
        n += 1;
    }
    Ok(n)
}

/// `transitions[s]`: one successor list per action.
struct StateSeed<'c, 'b> {
    ctx: &'c Ctx,
    builder: &'b mut SparseMdpBuilder,
    rewards: &'b [f64],
    state: usize,
    num_actions: usize,
    buf: &'b mut Vec<(usize, f64)>,
}

impl<'de> DeserializeSeed<'de> for StateSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for StateSeed<'_, '_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a list with one successor list per action")
    }

    fn visit_seq<S: SeqAccess<'de>>(self, mut seq: S) -> Result<(), S::Error> {
        let (ctx, state, na) = (self.ctx, self.state, self.num_actions);
        let shape = |found| MdpError::Shape {
            state: Some(state),
            field: format!("transitions[{state}]"),
            found,
            expected: na,
            size: "num_actions",
        };
        for action in 0..na {
            ctx.at(Loc::Pair(state, action));
            self.buf.clear();
            let seed = SuccessorsSeed {
                ctx,
                num_states: self.builder.sizes().0,
                buf: &mut *self.buf,
            };
            if seq.next_element_seed(seed)?.is_none() {
                return Err(ctx.fail(shape(action)));
            }
            self.builder
                .push(self.rewards[state * na + action], self.buf)
                .map_err(|e| ctx.fail(e))?;
        }
        ctx.at(Loc::TransitionRow(state));
        let extra = count_rest(&mut seq)?;
        if extra > 0 {
            return Err(ctx.fail(shape(na + extra)));
        }
        Ok(())
    }
}

/// `transitions[s][a]`: a list of `[next_state, probability]` pairs, appended to `buf`.
struct SuccessorsSeed<'c, 'b> {
    ctx: &'c Ctx,
    num_states: usize,
    buf: &'b mut Vec<(usize, f64)>,
}

impl<'de> DeserializeSeed<'de> for SuccessorsSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for SuccessorsSeed<'_, '_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a list of [next_state, probability] pairs")
    }

    fn visit_seq<S: SeqAccess<'de>>(self, mut seq: S) -> Result<(), S::Error> {
        loop {
            let seed = EntrySeed {
                ctx: self.ctx,
                num_states: self.num_states,
                position: self.buf.len(),
            };
            match seq.next_element_seed(seed)? {
                Some(entry) => self.buf.push(entry),
                None => return Ok(()),
            }
        }
    }
}

/// One `[next_state, probability]` pair.
struct EntrySeed<'c> {
    ctx: &'c Ctx,
    num_states: usize,
    position: usize,
}

impl EntrySeed<'_> {
    fn malformed<E: de::Error>(&self, what: &str) -> E {
        self.ctx.fail(self.ctx.parse_error(format!(
            "successor {} must be a [next_state, probability] pair, found {what}",
            self.position
        )))
    }
}

impl<'de> DeserializeSeed<'de> for EntrySeed<'_> {
    type Value = (usize, f64);
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(usize, f64), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for EntrySeed<'_> {
    type Value = (usize, f64);

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a [next_state, probability] pair")
    }

    fn visit_seq<S: SeqAccess<'de>>(self, mut seq: S) -> Result<(usize, f64), S::Error> {
        let index = IndexSeed {
            ctx: self.ctx,
            num_states: self.num_states,
        };
        let Some(next) = seq.next_element_seed(index)? else {
            return Err(self.malformed("an empty list"));
        };
        let Some(probability) = seq.next_element::<f64>()? else {
            return Err(self.malformed("no probability"));
        };
        if seq.next_element::<IgnoredAny>()?.is_some() {
            return Err(self.malformed("more than two entries"));
        }
        Ok((next, probability))
    }
}

/// A successor index: a non-negative integer below `num_states`.
struct IndexSeed<'c> {
    ctx: &'c Ctx,
    num_states: usize,
}

impl IndexSeed<'_> {
    fn out_of_range<E: de::Error>(&self, next: i128) -> E {
        let (state, action) = match self.ctx.loc.get() {
            Loc::Pair(s, a) => (s, a),
            _ => (0, 0),
        };
        self.ctx.fail(MdpError::SuccessorOutOfRange {
            state,
            action,
            next,
            num_states: self.num_states,
        })
    }
}

impl<'de> DeserializeSeed<'de> for IndexSeed<'_> {
    type Value = usize;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<usize, D::Error> {
        d.deserialize_u64(self)
    }
}

impl<'de> Visitor<'de> for IndexSeed<'_> {
    type Value = usize;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a state index (a non-negative integer)")
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<usize, E> {
        match usize::try_from(v) {
            Ok(next) if next < self.num_states => Ok(next),
            _ => Err(self.out_of_range(v.into())),
        }
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<usize, E> {
        if v < 0 {
            Err(self.out_of_range(v.into()))
        } else {
            self.visit_u64(v as u64)
        }
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<usize, E> {
        Err(self.ctx.fail(
            self.ctx
                .parse_error(format!("the next state {v} is not an integer index")),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::random::random_sparse;

    /// The example of the format spec.
    const SPEC: &str = r#"{
  "format": "rcal-mdp/1",
  "num_states": 3,
  "num_actions": 2,
  "gamma": 0.99,
  "rewards": [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
  "transitions": [
    [[[0, 0.5], [1, 0.5]], [[1, 1.0]]],
    [[[2, 1.0]],           [[0, 1.0]]],
    [[[2, 1.0]],           [[2, 1.0]]]
  ],
  "state_features": [[0.0], [1.0], [2.0]]
}"#;

    /// The spec's example with `from` replaced by `to` (which must occur exactly once).
    fn edit(from: &str, to: &str) -> String {
        assert_eq!(SPEC.matches(from).count(), 1, "{from:?} must occur once");
        SPEC.replace(from, to)
    }

    fn reject(text: &str) -> MdpError {
        match from_str(text) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => e,
        }
    }

    #[test]
    fn reads_the_spec_example() {
        let m = from_str(SPEC).unwrap();
        assert_eq!((m.num_states(), m.num_actions(), m.gamma()), (3, 2, 0.99));
        assert_eq!(m.rewards(), &[0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        assert_eq!(m.row(0, 0), (&[0u32, 1][..], &[0.5, 0.5][..]));
        assert_eq!(m.row(0, 1), (&[1u32][..], &[1.0][..]));
        assert_eq!(m.row(1, 1), (&[0u32][..], &[1.0][..]));
        assert_eq!(m.row(2, 0), (&[2u32][..], &[1.0][..]));
        assert_eq!(m.features().column(0).to_vec(), vec![0.0, 1.0, 2.0]);
    }

    #[test]
    fn features_default_to_the_state_index() {
        let text = edit(
            ",\n  \"state_features\": [[0.0], [1.0], [2.0]]",
            ", \"state_features\": null",
        );
        let with_null = from_str(&text).unwrap();
        let text = edit(",\n  \"state_features\": [[0.0], [1.0], [2.0]]", "");
        let absent = from_str(&text).unwrap();
        assert_eq!(absent, with_null);
        assert_eq!(absent, from_str(SPEC).unwrap());
    }

    #[test]
    fn integers_are_numbers() {
        let m = from_str(&edit(
            "[[2, 1.0]],           [[0, 1.0]]",
            "[[2, 1]], [[0, 1]]",
        ))
        .unwrap();
        assert_eq!(m.row(1, 0).1, &[1.0]);
    }

    #[test]
    fn fields_in_any_order() {
        // transitions first and format last: the second pass reads the transitions.
        let reordered = r#"{"state_features": [[0.0], [1.0], [2.0]],
          "transitions": [[[[0, 0.5], [1, 0.5]], [[1, 1.0]]], [[[2, 1.0]], [[0, 1.0]]],
                          [[[2, 1.0]], [[2, 1.0]]]],
          "rewards": [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
          "gamma": 0.99, "num_actions": 2, "num_states": 3, "format": "rcal-mdp/1"}"#;
        assert_eq!(from_str(reordered).unwrap(), from_str(SPEC).unwrap());
        // and an error found in the second pass still names its place
        let bad = reordered.replace("[[0, 1.0]]]", "[[0, 0.9]]]");
        assert!(matches!(
            reject(&bad),
            MdpError::ProbabilitySum {
                state: 1,
                action: 1,
                ..
            }
        ));
    }

    // One test per rejection of the spec.

    #[test]
    fn rejects_an_unknown_format() {
        let e = reject(&edit("rcal-mdp/1", "rcal-mdp/2"));
        assert_eq!(e, MdpError::UnknownFormat("rcal-mdp/2".into()));
        assert!(e.to_string().contains("rcal-mdp/2"));
        let e = reject(&edit("\"rcal-mdp/1\"", "1"));
        assert!(
            matches!(&e, MdpError::Parse { location, .. } if location == "field `format`"),
            "{e}"
        );
    }

    #[test]
    fn rejects_missing_fields() {
        for (field, line) in [
            ("format", "\"format\": \"rcal-mdp/1\",\n"),
            ("num_states", "\"num_states\": 3,\n"),
            ("num_actions", "\"num_actions\": 2,\n"),
            ("gamma", "\"gamma\": 0.99,\n"),
            (
                "rewards",
                "\"rewards\": [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]],\n",
            ),
        ] {
            let e = reject(&edit(line, ""));
            assert_eq!(e, MdpError::MissingField(field));
            assert_eq!(e.to_string(), format!("missing field `{field}`"));
        }
        let start = SPEC.find("\"transitions\"").unwrap();
        let end = SPEC.find("\"state_features\"").unwrap();
        let text = format!("{}{}", &SPEC[..start], &SPEC[end..]);
        assert_eq!(reject(&text), MdpError::MissingField("transitions"));
    }

    #[test]
    fn rejects_rewards_of_the_wrong_shape() {
        let e = reject(&edit(
            "[[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]]",
            "[[0, 0], [0, 1]]",
        ));
        assert_eq!(
            e.to_string(),
            "`rewards` has 2 entries, expected num_states = 3"
        );
        let e = reject(&edit(
            "[0.0, 1.0], [1.0, 1.0]]",
            "[0.0, 1.0, 2.0], [1.0, 1.0]]",
        ));
        assert_eq!(
            e.to_string(),
            "state 1: `rewards[1]` has 3 entries, expected num_actions = 2"
        );
    }

    #[test]
    fn rejects_transitions_of_the_wrong_shape() {
        // a state missing
        let e = reject(&edit(",\n    [[[2, 1.0]],           [[2, 1.0]]]", ""));
        assert_eq!(
            e.to_string(),
            "`transitions` has 2 entries, expected num_states = 3"
        );
        // a state too many
        let e = reject(&edit(
            "[[[2, 1.0]],           [[2, 1.0]]]\n",
            "[[[2, 1.0]], [[2, 1.0]]], [[[2, 1.0]], [[2, 1.0]]]\n",
        ));
        assert_eq!(
            e.to_string(),
            "`transitions` has 4 entries, expected num_states = 3"
        );
        // an action missing, an action too many
        let e = reject(&edit("[[[2, 1.0]],           [[0, 1.0]]]", "[[[2, 1.0]]]"));
        assert_eq!(
            e.to_string(),
            "state 1: `transitions[1]` has 1 entries, expected num_actions = 2"
        );
        let e = reject(&edit(
            "[[[2, 1.0]],           [[0, 1.0]]]",
            "[[[2, 1.0]], [[0, 1.0]], [[0, 1.0]]]",
        ));
        assert!(
            matches!(
                e,
                MdpError::Shape {
                    state: Some(1),
                    found: 3,
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn rejects_features_of_the_wrong_shape() {
        let e = reject(&edit("[[0.0], [1.0], [2.0]]", "[[0.0], [1.0]]"));
        assert_eq!(
            e.to_string(),
            "`state_features` has 2 entries, expected num_states = 3"
        );
    }

    #[test]
    fn rejects_features_of_unequal_length() {
        let e = reject(&edit("[[0.0], [1.0], [2.0]]", "[[0.0], [1.0], [2.0, 3.0]]"));
        assert_eq!(
            e,
            MdpError::FeatureLength {
                state: 2,
                found: 2,
                expected: 1
            }
        );
    }

    #[test]
    fn rejects_a_successor_out_of_range() {
        let e = reject(&edit("[[0, 1.0]]]", "[[3, 1.0]]]"));
        assert_eq!(
            e.to_string(),
            "state 1, action 1: successor 3 is out of range (num_states = 3)"
        );
        let e = reject(&edit("[[0, 1.0]]]", "[[-1, 1.0]]]"));
        assert!(matches!(
            e,
            MdpError::SuccessorOutOfRange {
                state: 1,
                action: 1,
                next: -1,
                ..
            }
        ));
        let e = reject(&edit("[[0, 1.0]]]", "[[18446744073709551615, 1.0]]]"));
        assert!(matches!(e, MdpError::SuccessorOutOfRange { .. }), "{e}");
        let e = reject(&edit("[[0, 1.0]]]", "[[0.0, 1.0]]]"));
        assert_eq!(
            e.to_string(),
            "state 1, action 1 (`transitions[1][1]`): the next state 0 is not an integer index"
        );
    }

    #[test]
    fn rejects_a_negative_probability() {
        let e = reject(&edit("[[[0, 0.5], [1, 0.5]]", "[[[0, -0.5], [1, 1.5]]"));
        assert_eq!(
            e,
            MdpError::BadProbability {
                state: 0,
                action: 0,
                next: 0,
                probability: -0.5
            }
        );
    }

    #[test]
    fn rejects_a_non_finite_probability() {
        // JSON has no NaN or infinity; a number too large for f64 is refused by the parser.
        let e = reject(&edit("[[[0, 0.5], [1, 0.5]]", "[[[0, 1e400], [1, 0.5]]"));
        assert!(
            matches!(&e, MdpError::Parse { location, .. }
                if location == "state 0, action 0 (`transitions[0][0]`)"),
            "{e}"
        );
        let e = reject(&edit("[[[0, 0.5], [1, 0.5]]", "[[[0, NaN], [1, 0.5]]"));
        assert!(e.to_string().starts_with("state 0, action 0"), "{e}");
    }

    #[test]
    fn rejects_probabilities_not_summing_to_one() {
        let e = reject(&edit("[[[0, 0.5], [1, 0.5]]", "[[[0, 0.5], [1, 0.4999]]"));
        assert!(matches!(
            e,
            MdpError::ProbabilitySum {
                state: 0,
                action: 0,
                ..
            }
        ));
        assert!(
            e.to_string()
                .starts_with("state 0, action 0: transition probabilities sum to 0.9999")
        );
        // within 1e-9 is accepted, and kept as written
        let m = from_str(&edit(
            "[[[0, 0.5], [1, 0.5]]",
            "[[[0, 0.5], [1, 0.5000000001]]",
        ))
        .unwrap();
        assert_eq!(m.row(0, 0).1, &[0.5, 0.5000000001]);
    }

    #[test]
    fn rejects_duplicate_successors() {
        let e = reject(&edit("[[[0, 0.5], [1, 0.5]]", "[[[1, 0.5], [1, 0.5]]"));
        assert_eq!(
            e.to_string(),
            "state 0, action 0: successor 1 is listed more than once"
        );
    }

    #[test]
    fn rejects_an_empty_successor_list() {
        let e = reject(&edit("[[0, 1.0]]]", "[]]"));
        assert_eq!(
            e,
            MdpError::NoSuccessors {
                state: 1,
                action: 1
            }
        );
    }

    #[test]
    fn rejects_malformed_pairs() {
        for (pair, what) in [
            ("[]", "an empty list"),
            ("[0]", "no probability"),
            ("[0, 1.0, 2]", "more than two entries"),
        ] {
            let e = reject(&edit("[[0, 1.0]]]", &format!("[{pair}]]")));
            assert_eq!(
                e.to_string(),
                format!(
                    "state 1, action 1 (`transitions[1][1]`): successor 0 must be a \
                     [next_state, probability] pair, found {what}"
                )
            );
        }
    }

    #[test]
    fn rejects_non_finite_rewards_and_features() {
        let e = reject(&edit("[1.0, 1.0]]", "[1.0, 1e999]]"));
        assert!(
            e.to_string()
                .starts_with("state 2, action 1 (`rewards[2][1]`): "),
            "{e}"
        );
        let e = reject(&edit("[[0.0], [1.0], [2.0]]", "[[0.0], [-1e999], [2.0]]"));
        assert!(
            e.to_string()
                .starts_with("state 1 (`state_features[1][0]`): "),
            "{e}"
        );
    }

    #[test]
    fn rejects_gamma_outside_the_unit_interval() {
        assert_eq!(reject(&edit("0.99", "1.0")), MdpError::Gamma(1.0));
        assert_eq!(reject(&edit("0.99", "-0.1")), MdpError::Gamma(-0.1));
        let e = reject(&edit("0.99", "\"0.99\""));
        assert!(
            e.to_string().starts_with("field `gamma`: invalid type"),
            "{e}"
        );
    }

    #[test]
    fn rejects_bad_sizes() {
        let e = reject(&edit("\"num_states\": 3", "\"num_states\": 0"));
        assert!(matches!(e, MdpError::Size { value: 0, .. }), "{e}");
        let e = reject(&edit("\"num_actions\": 2", "\"num_actions\": -2"));
        assert!(
            e.to_string()
                .starts_with("field `num_actions`: invalid value"),
            "{e}"
        );
        // a huge size with small lists is refused without allocating for it
        let e = reject(&edit("\"num_states\": 3", "\"num_states\": 4000000000"));
        assert!(matches!(e, MdpError::Shape { field, .. } if field == "rewards"));
    }

    #[test]
    fn rejects_unknown_and_repeated_fields() {
        let e = reject(&edit("\"state_features\"", "\"state_feature\""));
        assert!(
            e.to_string()
                .starts_with("field `state_feature`: unknown field"),
            "{e}"
        );
        let e = reject(&edit(
            "\"gamma\": 0.99,",
            "\"gamma\": 0.99, \"gamma\": 0.9,",
        ));
        assert_eq!(e.to_string(), "field `gamma`: given twice");
    }

    #[test]
    fn rejects_what_is_not_a_json_object() {
        for text in ["", "[]", "null", "{", "{\"format\": \"rcal-mdp/1\""] {
            assert!(matches!(
                reject(text),
                MdpError::Parse { .. } | MdpError::MissingField(_)
            ));
        }
        let e = reject(&format!("{SPEC} x"));
        assert!(e.to_string().starts_with("trailing characters"), "{e}");
    }

    #[test]
    fn corrupted_and_truncated_files_are_errors_not_panics() {
        for end in 0..SPEC.len() {
            assert!(
                from_str(&SPEC[..end]).is_err(),
                "prefix of {end} bytes accepted"
            );
        }
        let bytes = SPEC.as_bytes();
        for i in 0..bytes.len() {
            for c in [b'0', b'9', b'-', b'[', b']', b',', b'"', b'x', b'e', b' '] {
                let mut corrupt = bytes.to_vec();
                corrupt[i] = c;
                if let Ok(text) = std::str::from_utf8(&corrupt) {
                    let _ = from_str(text); // accepted or rejected, but never a panic
                }
            }
        }
    }

    fn bits(m: &SparseMdp) -> Vec<u64> {
        let mut out = vec![m.gamma().to_bits()];
        out.extend(m.rewards().iter().map(|x| x.to_bits()));
        for p in 0..m.num_pairs() {
            let (next, prob) = m.pair_row(p);
            out.extend(next.iter().map(|&n| n as u64));
            out.extend(prob.iter().map(|x| x.to_bits()));
        }
        out.extend(m.features().iter().map(|x| x.to_bits()));
        out
    }

    #[test]
    fn round_trip_is_exact() {
        let m = random_sparse(40, 3, 4, 0.95, 1).unwrap();
        // awkward floats in the features: shortest forms, extremes, subnormals
        let awkward = [
            0.1,
            1.0 / 3.0,
            5e-324,
            f64::MAX,
            -f64::MIN_POSITIVE,
            1e21,
            123456.789,
        ];
        let features = Array2::from_shape_fn((40, 2), |(s, j)| awkward[(s + j) % awkward.len()]);
        let mut b = SparseMdpBuilder::new(40, 3, 0.95, Duplicates::Reject).unwrap();
        for p in 0..m.num_pairs() {
            let (next, prob) = m.pair_row(p);
            let row: Vec<(usize, f64)> = next
                .iter()
                .map(|&n| n as usize)
                .zip(prob.to_vec())
                .collect();
            b.push(m.rewards()[p] * 1e-7, &row).unwrap();
        }
        let m = b.finish(Some(features)).unwrap();
        let text = to_string(&m);
        let back = from_str(&text).unwrap();
        assert_eq!(back, m);
        assert_eq!(bits(&back), bits(&m));
        assert_eq!(to_string(&back), text, "same MDP, same bytes");
    }

    #[test]
    fn writes_the_spec_layout() {
        let text = to_string(&from_str(SPEC).unwrap());
        let expected = "{\n  \"format\": \"rcal-mdp/1\",\n  \"num_states\": 3,\n  \"num_actions\": 2,\n  \"gamma\": 0.99,\n  \"rewards\": [\n    [0.0, 0.0],\n    [0.0, 1.0],\n    [1.0, 1.0]\n  ],\n  \"transitions\": [\n    [[[0, 0.5], [1, 0.5]], [[1, 1.0]]],\n    [[[2, 1.0]], [[0, 1.0]]],\n    [[[2, 1.0]], [[2, 1.0]]]\n  ],\n  \"state_features\": [\n    [0.0],\n    [1.0],\n    [2.0]\n  ]\n}\n";
        assert_eq!(text, expected);
    }

    #[test]
    fn save_and_load_name_the_file() {
        let dir = std::env::temp_dir().join(format!("rcal-format-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("m.json");
        let m = random_sparse(20, 2, 3, 0.9, 4).unwrap();
        save(&m, &path).unwrap();
        assert_eq!(load(&path).unwrap(), m);
        // only the file itself is left: the temporary was renamed
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("m.json")]);
        // a failed save (no such directory) leaves nothing and names the path
        let missing = dir.join("no-such-dir").join("m.json");
        let e = save(&m, &missing).unwrap_err();
        assert!(
            e.to_string().starts_with(&missing.display().to_string()),
            "{e}"
        );
        // a rejected file names the file
        std::fs::write(&path, edit("0.99", "1.5")).unwrap();
        let e = load(&path).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("{}: `gamma` = 1.5: must be in [0, 1)", path.display())
        );
        let e = load(dir.join("absent.json")).unwrap_err();
        assert!(matches!(e, MdpError::Io(_)), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]

            #[test]
            fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
                let _ = from_str(&text);
            }

            #[test]
            fn random_json_like_text_never_panics(
                text in r#"\{("[a-z_]{1,12}": ?(\[|\]|[0-9.e-]{1,6}|,|"rcal-mdp/1"| ){0,30},?){0,8}\}"#
            ) {
                let _ = from_str(&text);
            }

            #[test]
            fn random_mdps_round_trip(
                ns in 1usize..30, na in 1usize..4, nb in 1usize..5,
                gamma in 0.0f64..0.999, seed in any::<u64>()
            ) {
                let m = random_sparse(ns, na, nb.min(ns), gamma, seed).unwrap();
                let text = to_string(&m);
                let back = from_str(&text).unwrap();
                prop_assert_eq!(bits(&back), bits(&m));
                prop_assert_eq!(back, m);
            }
        }
    }
}
