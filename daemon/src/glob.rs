//! Path globs that narrow a search to some takes (issue 13, `--files`): `*` matches within one
//! folder, `**` across folders (`a/**/b` also matches `a/b`), `?` one character other than
//! `/`; everything else matches itself. A pattern without `/` matches a take's file name in any
//! folder (`*.fbx`, `walk_*`), one with `/` the whole archive path (`cmu/**`, `2026-*/*.bvh`).

use crate::error::{Error, Result};

/// Most globs one search may carry.
pub const MAX_GLOBS: usize = 16;
/// Longest glob, in bytes.
pub const MAX_GLOB_LEN: usize = 256;

#[derive(Clone, Debug, PartialEq, Eq)]
enum Token {
    Literal(String),
    /// `?`
    One,
    /// `*`
    Star,
    /// `**`, and `**/` (zero or more whole folders).
    Stars {
        slash: bool,
    },
}

/// One compiled glob.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Glob {
    text: String,
    tokens: Vec<Token>,
    /// Matches the file name only (the pattern has no `/`).
    name_only: bool,
}

impl Glob {
    /// Compiles `pattern`; an empty one or one longer than [`MAX_GLOB_LEN`] is refused.
    pub fn new(pattern: &str) -> Result<Glob> {
        if pattern.is_empty() {
            return Err(Error::BadArgument("files: an empty glob".into()));
        }
        if pattern.len() > MAX_GLOB_LEN {
            return Err(Error::BadArgument(format!(
                "files: a glob of {} bytes, at most {MAX_GLOB_LEN}",
                pattern.len()
            )));
        }
        let mut tokens = Vec::new();
        let mut literal = String::new();
        let mut chars = pattern.chars().peekable();
        let flush = |literal: &mut String, tokens: &mut Vec<Token>| {
            if !literal.is_empty() {
                tokens.push(Token::Literal(std::mem::take(literal)));
            }
        };
        while let Some(c) = chars.next() {
            match c {
                '?' => {
                    flush(&mut literal, &mut tokens);
                    tokens.push(Token::One);
                }
                '*' if chars.peek() == Some(&'*') => {
                    chars.next();
                    while chars.peek() == Some(&'*') {
                        chars.next();
                    }
                    let slash = chars.peek() == Some(&'/');
                    if slash {
                        chars.next();
                    }
                    flush(&mut literal, &mut tokens);
                    tokens.push(Token::Stars { slash });
                }
                '*' => {
                    flush(&mut literal, &mut tokens);
                    if tokens.last() != Some(&Token::Star) {
                        tokens.push(Token::Star);
                    }
                }
                c => literal.push(c),
            }
        }
        flush(&mut literal, &mut tokens);
        Ok(Glob {
            text: pattern.to_string(),
            tokens,
            name_only: !pattern.contains('/'),
        })
    }

    /// The pattern as given.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Whether the archive path `path` matches.
    pub fn matches(&self, path: &str) -> bool {
        let subject = if self.name_only {
            path.rsplit('/').next().unwrap_or(path)
        } else {
            path
        };
        let s = subject.as_bytes();
        // `at[i]`: the tokens so far can match `s[..i]`.
        let mut at = vec![false; s.len() + 1];
        at[0] = true;
        let mut next = vec![false; s.len() + 1];
        for token in &self.tokens {
            next.fill(false);
            match token {
                Token::Literal(lit) => {
                    let lit = lit.as_bytes();
                    for i in 0..=s.len() {
                        if at[i] && s[i..].starts_with(lit) {
                            next[i + lit.len()] = true;
                        }
                    }
                }
                Token::One => {
                    // One character other than `/` (UTF-8: a lead byte and its continuations).
                    for i in 0..s.len() {
                        if at[i] && s[i] != b'/' && !is_continuation(s[i]) {
                            let mut j = i + 1;
                            while j < s.len() && is_continuation(s[j]) {
                                j += 1;
                            }
                            next[j] = true;
                        }
                    }
                }
                Token::Star => {
                    let mut open = false;
                    for i in 0..=s.len() {
                        open = at[i] || (open && i > 0 && s[i - 1] != b'/');
                        next[i] = open;
                    }
                }
                Token::Stars { slash } => {
                    let mut open = false;
                    for i in 0..=s.len() {
                        // `**/` matches nothing, or anything that ends in `/`.
                        let reach = if *slash {
                            open && i > 0 && s[i - 1] == b'/'
                        } else {
                            open
                        };
                        open |= at[i];
                        next[i] = at[i] || reach;
                    }
                }
            }
            std::mem::swap(&mut at, &mut next);
        }
        at[s.len()]
    }
}

fn is_continuation(b: u8) -> bool {
    b & 0xC0 == 0x80
}

/// The takes a search may return: all, or those matching any of some globs.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FileFilter {
    globs: Vec<Glob>,
}

impl FileFilter {
    /// Compiles `patterns` (at most [`MAX_GLOBS`]); none means every take.
    pub fn new(patterns: &[String]) -> Result<FileFilter> {
        if patterns.len() > MAX_GLOBS {
            return Err(Error::BadArgument(format!(
                "files: {} globs given, at most {MAX_GLOBS}",
                patterns.len()
            )));
        }
        Ok(FileFilter {
            globs: patterns
                .iter()
                .map(|p| Glob::new(p))
                .collect::<Result<_>>()?,
        })
    }

    /// Whether every take passes.
    pub fn is_all(&self) -> bool {
        self.globs.is_empty()
    }

    /// Whether the take at `path` passes.
    pub fn allows(&self, path: &str) -> bool {
        self.globs.is_empty() || self.globs.iter().any(|g| g.matches(path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(pattern: &str, path: &str) -> bool {
        Glob::new(pattern).unwrap().matches(path)
    }

    #[test]
    fn stars_within_and_across_folders() {
        assert!(m("cmu/*", "cmu/take_000.bvh"));
        assert!(!m("cmu/*", "cmu/day1/take_000.bvh"));
        assert!(m("cmu/**", "cmu/day1/take_000.bvh"));
        assert!(m("cmu/**/*.bvh", "cmu/take.bvh"));
        assert!(m("cmu/**/*.bvh", "cmu/a/b/take.bvh"));
        assert!(!m("cmu/**/*.bvh", "cmux/take.bvh"));
        assert!(m("**/take_00?.bvh", "a/take_007.bvh"));
        assert!(!m("**/take_00?.bvh", "a/take_0071.bvh"));
        assert!(m("*/walk_*", "bandai/walk_001.bvh"));
        assert!(!m("*/walk_*", "walk_001.bvh"));
        assert!(m("a*b*c", "aXbYbc"));
        assert!(m("a*b*c", "abc"));
        assert!(!m("a*b*c", "ab/c"));
        assert!(m("day?/x", "dayé/x"));
    }

    #[test]
    fn a_pattern_without_slash_matches_the_name() {
        assert!(m("*.fbx", "rigs/mixamo/jump.fbx"));
        assert!(!m("*.fbx", "rigs/mixamo/jump.bvh"));
        assert!(m("walk_*", "walk_001.bvh"));
        assert!(m("exact.bvh", "x/y/exact.bvh"));
        assert!(!m("exact.bvh", "x/y/inexact.bvh"));
    }

    #[test]
    fn filters_and_their_limits() {
        let f = FileFilter::new(&["cmu/**".into(), "*.fbx".into()]).unwrap();
        assert!(f.allows("cmu/a.bvh") && f.allows("z/a.fbx") && !f.allows("z/a.bvh"));
        assert!(FileFilter::new(&[]).unwrap().allows("anything"));
        let err = |p: Vec<String>| FileFilter::new(&p).unwrap_err().to_string();
        assert!(err(vec!["".into()]).contains("empty glob"));
        assert!(err(vec!["x".repeat(300)]).contains("300 bytes"));
        assert!(err(vec!["a".into(); 17]).contains("17 globs"));
    }
}
