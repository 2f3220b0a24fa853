//! The key expressions a cab and the centre use on Zenoh, and the cab names allowed in them.
//!
//! | key | what | who |
//! |---|---|---|
//! | `crane/<cab>/state` | every state, the `/api/state` JSON (one per 10 ms bus cycle) | the cab puts |
//! | `crane/<cab>/scores` | each move's score, as the station's `score` message | the cab puts |
//! | `crane/<cab>/alarms` | mode, faults, alarms and host link when they change, and every second | the cab puts |
//! | `crane/<cab>/run` | a new run (`type` `run`, as `/api/run`) and bay changes (`type` `bay`) | the cab puts |
//! | `crane/<cab>/cmd` | a command, the `/api/command` JSON; the reply is `{"ok":true}` (with `result` for `clear`) or `{"ok":false,"error":…}` | the cab answers (the exact key only) |
//! | `crane/<cab>/info` | `{"type":"info","cab","run","runs","scores","levers"}`: what a centre that starts late needs | the cab answers |
//! | `crane/<cab>/report` | the debrief HTML (`?run=N` an older run) | the cab answers |

/// The prefix of every key.
pub const ROOT: &str = "crane";
/// Longest cab name.
pub const MAX_CAB_CHARS: usize = 32;

/// Why a name cannot be a cab's.
#[derive(Debug, Clone, PartialEq)]
pub enum CabNameError {
    /// Empty, or longer than [`MAX_CAB_CHARS`].
    Length(String),
    /// A character other than an ASCII letter, digit, `-` or `_`.
    Char {
        /// The name.
        name: String,
        /// The first such character.
        c: char,
    },
}

impl std::fmt::Display for CabNameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Length(name) => write!(f, "cab name {name:?}: expected 1 to {MAX_CAB_CHARS} characters"),
            Self::Char { name, c } => {
                write!(f, "cab name {name:?}: {c:?} is not allowed; use letters, digits, - and _")
            }
        }
    }
}

impl std::error::Error for CabNameError {}

/// `name` is fit to be a cab's name: 1 to 32 ASCII letters, digits, `-` or `_` (no key
/// expression wildcard or separator can hide in it).
pub fn check_cab(name: &str) -> Result<(), CabNameError> {
    if name.is_empty() || name.len() > MAX_CAB_CHARS {
        return Err(CabNameError::Length(name.into()));
    }
    if let Some(c) = name.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_')) {
        return Err(CabNameError::Char { name: name.into(), c });
    }
    Ok(())
}

/// `crane/<cab>/<what>`.
pub fn key(cab: &str, what: &str) -> String {
    format!("{ROOT}/{cab}/{what}")
}

/// The cab and the last part of a key `crane/<cab>/<what>`, when it is one.
pub fn split(key: &str) -> Option<(&str, &str)> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let (cab, what) = rest.split_once('/')?;
    (check_cab(cab).is_ok() && !what.contains('/')).then_some((cab, what))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cab_names_cannot_carry_wildcards_or_separators() {
        for ok in ["cab1", "Cab-2", "bay_3", &"x".repeat(32)] {
            assert_eq!(check_cab(ok), Ok(()), "{ok}");
        }
        for bad in ["", &"x".repeat(33)] {
            assert_eq!(check_cab(bad), Err(CabNameError::Length(bad.into())), "{bad}");
        }
        for (bad, c) in
            [("*", '*'), ("**", '*'), ("a/b", '/'), ("cab$", '$'), ("cab 1", ' '), ("ümlaut", 'ü')]
        {
            assert_eq!(check_cab(bad), Err(CabNameError::Char { name: bad.into(), c }), "{bad}");
        }
        for (bad, c) in [("a?b", '?'), ("a#b", '#')] {
            assert_eq!(check_cab(bad), Err(CabNameError::Char { name: bad.into(), c }), "{bad}");
        }
        assert_eq!(split("crane/cab1/state"), Some(("cab1", "state")));
        assert_eq!(split(&key("cab2", "cmd")), Some(("cab2", "cmd")));
        for bad in ["crane/cab1", "crane/*/state", "crane/a/b/c", "other/cab1/state", "cranex/cab1/state"] {
            assert_eq!(split(bad), None, "{bad}");
        }
    }
}
