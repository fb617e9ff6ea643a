//! The error vocabulary every layer shares: a place in a user's file ([`FileLoc`]), an
//! input that is wrong there ([`InputError`]), an operation on a path that the system
//! refused ([`IoError`]), and who is at fault ([`Culprit`]), which decides the exit code.
//!
//! Each subsystem has its own error enum built from these and from the errors of the
//! layers below it, with the source chained (`scene`, `render`, `asset`, `facade`,
//! `sequence`, `cache`, `exec`, `commands`). Only `cli` knows about flags: it maps a
//! setting that failed its check to the flag that set it.

use std::fmt;
use std::path::{Path, PathBuf};

/// A position in a user's input file, 1-based like compilers print it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileLoc {
    pub file: PathBuf,
    pub line: u64,
    pub column: u64,
}

impl FileLoc {
    pub(crate) fn new(file: &Path, line: u64, column: u64) -> Self {
        FileLoc {
            file: file.to_path_buf(),
            line,
            column,
        }
    }

    /// The location of a whole file, when no finer position is known.
    pub(crate) fn file_only(file: &Path) -> Self {
        FileLoc {
            file: file.to_path_buf(),
            line: 0,
            column: 0,
        }
    }
}

impl fmt::Display for FileLoc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (0, _) => write!(f, "{}", self.file.display()),
            (l, 0) => write!(f, "{}:{}", self.file.display(), l),
            (l, c) => write!(f, "{}:{}:{}", self.file.display(), l, c),
        }
    }
}

/// A user's input is wrong at a known place: exit code 2.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{loc}: {message}")]
pub struct InputError {
    pub loc: FileLoc,
    pub message: String,
    /// An excerpt of the source with a caret under the offending column.
    pub snippet: Option<String>,
}

impl InputError {
    pub(crate) fn new(loc: FileLoc, message: impl Into<String>) -> Self {
        InputError {
            loc,
            message: message.into(),
            snippet: None,
        }
    }
}

/// What was being done to a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IoOp {
    Read,
    Write,
    Create,
    Rename,
    Remove,
    List,
    Lock,
}

impl fmt::Display for IoOp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            IoOp::Read => "read",
            IoOp::Write => "write",
            IoOp::Create => "create",
            IoOp::Rename => "rename",
            IoOp::Remove => "remove",
            IoOp::List => "list",
            IoOp::Lock => "lock",
        })
    }
}

/// The system refused an operation on a path: exit code 1 (the machine's fault, unless
/// the path is an input the user named, which its layer reports as an [`InputError`]).
#[derive(Debug, thiserror::Error)]
#[error("cannot {op} {}: {source}", path.display())]
pub struct IoError {
    pub op: IoOp,
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

impl IoError {
    pub(crate) fn new(op: IoOp, path: &Path, source: std::io::Error) -> Self {
        IoError {
            op,
            path: path.to_path_buf(),
            source,
        }
    }
}

/// `.io(IoOp::Read, path)?` on any `std::io::Result`.
pub(crate) trait IoContext<T> {
    fn io(self, op: IoOp, path: &Path) -> std::result::Result<T, IoError>;
}

impl<T> IoContext<T> for std::io::Result<T> {
    fn io(self, op: IoOp, path: &Path) -> std::result::Result<T, IoError> {
        self.map_err(|e| IoError::new(op, path, e))
    }
}

/// Who is at fault for an error, which decides the exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Culprit {
    /// The input: a malformed or inconsistent file, a missing input, a bad flag (exit 2).
    Input,
    /// The machine or the program: I/O on outputs, a crashed task, a bug (exit 1).
    Machine,
    /// Another process holds the cache or the output folder: try again later (exit 75).
    Busy,
}

impl Culprit {
    pub(crate) fn exit_code(self) -> i32 {
        match self {
            Culprit::Input => exit_code::BAD_INPUT,
            Culprit::Machine => exit_code::FAILURE,
            Culprit::Busy => exit_code::BUSY,
        }
    }
}

/// Exit codes, documented in the README.
pub(crate) mod exit_code {
    /// A failure that is not the input's fault (I/O on output, internal error).
    pub(crate) const FAILURE: i32 = 1;
    /// Bad input: a malformed or inconsistent scene file, a missing input file, a bad flag.
    pub(crate) const BAD_INPUT: i32 = 2;
    /// The cache or the output folder is locked by another run: a script may retry
    /// (sysexits' EX_TEMPFAIL).
    pub(crate) const BUSY: i32 = 75;
}

/// Turns a serde-saphyr error in `text` (the file's contents) into an [`InputError`]
/// that names `file`.
pub(crate) fn from_yaml_error(file: &Path, text: &str, err: &serde_saphyr::Error) -> InputError {
    let (mut line, mut column) = err
        .location()
        .map(|l| (l.line(), l.column()))
        .unwrap_or((0, 0));
    // The scanner reports a tab where the scalar before it began (often the line above):
    // the place to fix is the tab itself.
    if err.to_string().contains("found a tab")
        && let Some((l, c)) = first_tab_from(text, line)
    {
        (line, column) = (l, c);
    }
    let plain = err.without_snippet().to_string();
    // The error as raised, under the snippet and alias wrappers.
    let mut inner = err;
    while let serde_saphyr::Error::WithSnippet { error, .. }
    | serde_saphyr::Error::AliasError { error, .. } = inner
    {
        inner = error;
    }
    let message = match inner {
        serde_saphyr::Error::Budget { breach, .. } => describe_yaml_breach(breach),
        _ => strip_saphyr_prefix(&plain).to_string(),
    };
    let name = file.display().to_string();
    let rendered =
        err.render_with_options(serde_saphyr::render_options! { source_name: Some(&name) });
    // The first rendered line repeats the message; keep only the excerpt below it.
    let mut snippet: String = rendered.lines().skip(1).collect::<Vec<_>>().join("\n");
    if let serde_saphyr::Error::Budget { breach, .. } = inner {
        snippet = snippet.replace(&format!("budget breached: {breach:?}"), &message);
    }
    InputError {
        loc: FileLoc::new(file, line, column),
        message,
        snippet: (!snippet.trim().is_empty()).then_some(snippet),
    }
}

/// The first tab at or after 1-based `line`: its line and column (1-based).
fn first_tab_from(text: &str, line: u64) -> Option<(u64, u64)> {
    text.lines()
        .enumerate()
        .skip(line.saturating_sub(1) as usize)
        .find_map(|(i, l)| {
            l.find('\t')
                .map(|c| (i as u64 + 1, l[..c].chars().count() as u64 + 1))
        })
}

/// Why a YAML budget (`settings::limits::yaml_options`) stopped a parse, in the limits'
/// own terms: which one to raise.
fn describe_yaml_breach(breach: &serde_saphyr::budget::BudgetBreach) -> String {
    use serde_saphyr::budget::BudgetBreach as B;
    match breach {
        B::Nodes { nodes } => {
            format!("the file has more YAML values than limits.yaml_nodes allows ({nodes} reached)")
        }
        B::Events { events } => format!(
            "the file has more YAML values than limits.yaml_nodes allows ({events} parser events reached)"
        ),
        B::Depth { depth } => {
            format!("the YAML nests deeper than limits.yaml_depth allows ({depth} levels reached)")
        }
        B::ScalarBytes { .. } => {
            "the file's values add up to more bytes than limits.yaml_bytes allows".to_string()
        }
        other => format!("the YAML exceeds a parser limit ({other:?})"),
    }
}

/// serde-saphyr prefixes messages with "error: line L column C: " and some end with
/// " at line L, column C"; the location is printed by [`FileLoc`] already.
fn strip_saphyr_prefix(s: &str) -> &str {
    let s = s.strip_prefix("error: ").unwrap_or(s);
    let s = match s.rfind(" at line ") {
        Some(i)
            if s[i + 9..]
                .split(", column ")
                .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_digit())) =>
        {
            &s[..i]
        }
        _ => s,
    };
    if let Some((head, rest)) = s.strip_prefix("line ").and_then(|r| r.split_once(": "))
        && head
            .split(" column ")
            .all(|p| p.chars().all(|c| c.is_ascii_digit()))
    {
        return rest;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saphyr_prefix_is_removed_but_messages_with_colons_survive() {
        assert_eq!(
            strip_saphyr_prefix("error: line 4 column 5: unknown field `x`"),
            "unknown field `x`"
        );
        assert_eq!(
            strip_saphyr_prefix("error: expected: a number"),
            "expected: a number"
        );
        assert_eq!(
            strip_saphyr_prefix(
                "error: line 2 column 57: invalid floating point at line 2, column 57"
            ),
            "invalid floating point"
        );
    }

    #[test]
    fn file_loc_prints_like_a_compiler() {
        let l = FileLoc::new(Path::new("a/b.yaml"), 3, 7);
        assert_eq!(l.to_string(), "a/b.yaml:3:7");
        assert_eq!(FileLoc::file_only(Path::new("x.obj")).to_string(), "x.obj");
    }
}
