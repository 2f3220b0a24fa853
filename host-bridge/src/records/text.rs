//! Names and free text as they enter the records (length-limited, no control characters)
//! and as they leave them (escaped for HTML and CSV).

/// Longest trainee name, in characters.
pub const MAX_NAME_CHARS: usize = 64;
/// Longest free text (an event's detail, a session's name), in characters; longer is cut.
pub const MAX_TEXT_CHARS: usize = 256;

/// Why a trainee's name is not fit for the records.
#[derive(Debug, Clone, PartialEq)]
pub enum NameError {
    /// Nothing but blanks.
    Empty,
    /// Longer than [`MAX_NAME_CHARS`] characters (this many).
    TooLong(usize),
    /// A control character, `/` or `\`.
    Char {
        /// The name, cut to 32 characters.
        name: String,
        /// The character.
        c: char,
    },
}

impl std::fmt::Display for NameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Empty => f.write_str("trainee name is empty"),
            Self::TooLong(n) => write!(f, "trainee name of {n} characters; at most {MAX_NAME_CHARS}"),
            Self::Char { name, c } => write!(
                f,
                "trainee name {name:?}: character {c:?} not allowed (no control characters, `/` or `\\`)"
            ),
        }
    }
}

impl std::error::Error for NameError {}

/// A trainee's name as given: trimmed, 1 to [`MAX_NAME_CHARS`] characters, no control
/// characters and no `/` or `\` (the name is a part of the station's URLs).
pub fn trainee_name(s: &str) -> Result<String, NameError> {
    let t = s.trim();
    let n = t.chars().count();
    if n == 0 {
        return Err(NameError::Empty);
    }
    if n > MAX_NAME_CHARS {
        return Err(NameError::TooLong(n));
    }
    if let Some(c) = t.chars().find(|c| c.is_control() || *c == '/' || *c == '\\') {
        return Err(NameError::Char { name: shorten(t, 32), c });
    }
    Ok(t.to_string())
}

/// Free text for the records: control characters become spaces, cut to
/// [`MAX_TEXT_CHARS`] characters (the cut marked with `…`).
pub fn free_text(s: &str) -> String {
    let clean: String = s.chars().map(|c| if c.is_control() { ' ' } else { c }).collect();
    shorten(&clean, MAX_TEXT_CHARS)
}

/// `s` cut to `max` characters, the cut marked with `…`.
fn shorten(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        return s.to_string();
    }
    let mut out: String = s.chars().take(max.saturating_sub(1)).collect();
    out.push('…');
    out
}

/// `s` escaped for HTML text and attribute values.
pub fn html(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// `s` as one CSV cell (RFC 4180 quoting); a text starting with `=`, `+`, `-`, `@` or a tab
/// gets a leading `'` so a spreadsheet shows it instead of running it as a formula.
pub fn csv_cell(s: &str) -> String {
    let guarded =
        if s.starts_with(['=', '+', '-', '@', '\t', '\r']) { format!("'{s}") } else { s.to_string() };
    if guarded.contains([',', '"', '\n', '\r']) || guarded != guarded.trim() {
        format!("\"{}\"", guarded.replace('"', "\"\""))
    } else {
        guarded
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_trimmed_limited_and_refused_with_the_reason() {
        assert_eq!(trainee_name("  Ana Díaz ").unwrap(), "Ana Díaz");
        assert_eq!(trainee_name("   "), Err(NameError::Empty));
        assert_eq!(trainee_name(&"é".repeat(65)), Err(NameError::TooLong(65)));
        assert!(trainee_name(&"é".repeat(64)).is_ok(), "characters, not bytes");
        assert_eq!(trainee_name("a/b"), Err(NameError::Char { name: "a/b".into(), c: '/' }));
        assert_eq!(trainee_name("a\u{7}b"), Err(NameError::Char { name: "a\u{7}b".into(), c: '\u{7}' }));
    }

    #[test]
    fn text_is_cut_and_escaped_where_shown() {
        let t = free_text(&format!("a\nb{}", "x".repeat(400)));
        assert_eq!(t.chars().count(), MAX_TEXT_CHARS);
        assert!(t.starts_with("a b") && t.ends_with('…'));
        assert_eq!(html("<script>\"x\" & 'y'"), "&lt;script&gt;&quot;x&quot; &amp; &#39;y&#39;");
        assert_eq!(csv_cell("plain"), "plain");
        assert_eq!(csv_cell("a,\"b\""), "\"a,\"\"b\"\"\"");
        assert_eq!(csv_cell("=HYPERLINK(1)"), "'=HYPERLINK(1)");
    }
}
