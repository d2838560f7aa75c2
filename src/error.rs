//! Error type of the whole crate: every failure names the file (where there is one) and the problem.

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, and where.
#[derive(Debug)]
pub enum Error {
    /// Reading or writing a file failed.
    Io { path: PathBuf, source: std::io::Error },
    /// A file could be read but its content is malformed.
    Parse { path: PathBuf, message: String },
    /// A value is out of range or inconsistent (NaN vertex, zero-sized image, ...).
    /// `path` names the scene or model file the value came from, when known.
    Invalid { path: Option<PathBuf>, message: String },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io { path: path.as_ref().to_path_buf(), source }
    }
    pub fn parse(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Parse { path: path.as_ref().to_path_buf(), message: message.into() }
    }
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::Invalid { path: None, message: message.into() }
    }
    pub fn invalid_in(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Invalid { path: Some(path.as_ref().to_path_buf()), message: message.into() }
    }
    /// Attach a file name to an error that has none yet.
    pub fn in_file(self, path: impl AsRef<Path>) -> Self {
        match self {
            Error::Invalid { path: None, message } => Error::invalid_in(path, message),
            other => other,
        }
    }
}

/// `s` cut to at most `max` bytes (at a character boundary), with the length of the rest noted:
/// messages quote bad values, and a bad value can be megabytes long.
pub fn clip(s: &str, max: usize) -> String {
    if s.len() <= max {
        return s.to_string();
    }
    let mut end = max;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}… ({} more bytes)", &s[..end], s.len() - end)
}

/// A message as displayed: each line at most [`MAX_LINE`] bytes, at most [`MAX_LINES`] lines
/// (file names at most 160 bytes), so that no error quotes more than ~100 bytes of a bad value
/// beyond its explanation.
fn clip_message(m: &str) -> String {
    let lines: Vec<&str> = m.lines().collect();
    let clip_line = |l: &str| {
        // A parser's source excerpt (`12 | text`, `   | ^^^`) quotes the file: 100 bytes of it.
        let t = l.trim_start();
        let excerpt = t.starts_with('|') || t.split_once(" |").is_some_and(|(n, _)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
        let l = clip_quoted(&clip_quoted(l, MAX_QUOTE, '"'), MAX_QUOTE, '`');
        let l = l.split(' ').map(|w| clip(w, MAX_QUOTE + 20)).collect::<Vec<_>>().join(" ");
        if excerpt { clip(&l, MAX_QUOTE + 20) } else { clip_middle(&l, MAX_LINE) }
    };
    let mut out: Vec<String> = lines.iter().take(MAX_LINES).map(|l| clip_line(l)).collect();
    if lines.len() > MAX_LINES {
        out.push(format!("… ({} more lines)", lines.len() - MAX_LINES));
    }
    out.join("\n")
}

/// `s` cut to about `max` bytes by leaving out its middle: the end of a message is its hint
/// (the valid keys, what to do), so it is kept.
fn clip_middle(s: &str, max: usize) -> String {
    if s.len() <= max {
        return s.to_string();
    }
    let (mut head, mut tail) = (max * 2 / 3, s.len() - max / 3);
    while !s.is_char_boundary(head) {
        head -= 1;
    }
    while !s.is_char_boundary(tail) {
        tail += 1;
    }
    format!("{} … ({} bytes left out) … {}", &s[..head], tail - head, &s[tail..])
}

/// Every part of `l` quoted by `q` cut to `max` bytes.
fn clip_quoted(l: &str, max: usize, q: char) -> String {
    let parts: Vec<&str> = l.split(q).collect();
    parts.iter().enumerate().map(|(i, p)| if i % 2 == 1 { clip(p, max) } else { p.to_string() }).collect::<Vec<_>>().join(&q.to_string())
}

/// Longest quoted value in a displayed error message (bytes).
pub const MAX_QUOTE: usize = 100;
/// Longest line of a displayed error message (bytes; a longer one loses its middle, never its
/// end).
pub const MAX_LINE: usize = 1000;
/// Most lines of a displayed error message.
pub const MAX_LINES: usize = 12;

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = |path: &PathBuf| clip(&path.display().to_string(), 160);
        match self {
            Error::Io { path, source } => write!(f, "{}: {}", p(path), clip_message(&source.to_string())),
            Error::Parse { path, message } => write!(f, "{}: {}", p(path), clip_message(message)),
            Error::Invalid { path: Some(path), message } => write!(f, "{}: {}", p(path), clip_message(message)),
            Error::Invalid { path: None, message } => write!(f, "{}", clip_message(message)),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A long explanation keeps its end (the hint) and a bad value is still cut to ~100 bytes.
    #[test]
    fn long_messages_keep_their_hint() {
        let list: Vec<String> = (0..50).map(|i| format!("`key_number_{i}`")).collect();
        let m = format!("unknown field `typo`, expected one of {}", list.join(", "));
        let shown = Error::invalid(m.clone()).to_string();
        assert_eq!(shown, m, "a 1 kB line of valid keys is shown whole");
        let m = format!("{} — hint: do this", "word ".repeat(400));
        let shown = Error::invalid(m.clone()).to_string();
        assert!(shown.len() <= MAX_LINE + 40 && shown.ends_with("hint: do this") && shown.contains("bytes left out"), "{shown}");
        let shown = Error::invalid(format!("bad value \"{}\": use a number", "x".repeat(5000))).to_string();
        assert!(shown.len() < 200 && shown.ends_with(": use a number"), "{shown}");
    }
}
