//! Line-oriented tokenising shared by the OBJ and OFF readers.

use std::str::{FromStr, SplitAsciiWhitespace};

use super::ParseError;

/// The non-blank lines of a text file with their 1-based numbers; everything from `#` to
/// the end of a line is a comment and removed first (bytes inside comments need not be
/// UTF-8).
pub(super) struct Lines<'a> {
    rest: &'a [u8],
    number: usize,
}

impl<'a> Lines<'a> {
    pub(super) fn new(bytes: &'a [u8]) -> Self {
        Lines {
            rest: bytes,
            number: 0,
        }
    }

    /// The number of the line returned last (0 before the first).
    pub(super) fn number(&self) -> usize {
        self.number
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = Result<Line<'a>, ParseError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.rest.is_empty() {
            let end = self
                .rest
                .iter()
                .position(|&b| b == b'\n')
                .unwrap_or(self.rest.len());
            let (raw, rest) = self.rest.split_at(end);
            self.rest = rest.get(1..).unwrap_or(&[]);
            self.number += 1;
            let code = raw.split(|&b| b == b'#').next().unwrap_or(&[]);
            let text = match std::str::from_utf8(code) {
                Ok(text) => text.trim(),
                Err(_) => {
                    return Some(Err(ParseError::at_line(
                        self.number,
                        "not text (invalid UTF-8 outside a comment)",
                    )))
                }
            };
            if !text.is_empty() {
                return Some(Ok(Line {
                    number: self.number,
                    tokens: text.split_ascii_whitespace(),
                }));
            }
        }
        None
    }
}

/// One non-blank line split into whitespace-separated tokens.
pub(super) struct Line<'a> {
    /// 1-based line number.
    pub(super) number: usize,
    /// The remaining tokens.
    pub(super) tokens: SplitAsciiWhitespace<'a>,
}

impl<'a> Line<'a> {
    /// The next token, or an error naming `what` was expected.
    pub(super) fn token(&mut self, what: &str) -> Result<&'a str, ParseError> {
        self.tokens
            .next()
            .ok_or_else(|| ParseError::at_line(self.number, format!("missing {what}")))
    }

    /// The next token parsed as `T`, or an error naming `what` was expected.
    pub(super) fn parse<T: FromStr>(&mut self, what: &str) -> Result<T, ParseError> {
        let token = self.token(what)?;
        token
            .parse()
            .map_err(|_| ParseError::at_line(self.number, format!("bad {what} '{token}'")))
    }

    /// Three floating-point numbers.
    pub(super) fn parse3(&mut self, what: &str) -> Result<[f64; 3], ParseError> {
        Ok([self.parse(what)?, self.parse(what)?, self.parse(what)?])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skips_comments_and_blank_lines_and_counts_them() {
        let text = b"# head\n\n  a b # tail \xff\r\n\t\nc\r\n";
        let lines: Vec<(usize, Vec<&str>)> = Lines::new(text)
            .map(|l| {
                let l = l.unwrap();
                (l.number, l.tokens.collect())
            })
            .collect();
        assert_eq!(lines, vec![(3, vec!["a", "b"]), (5, vec!["c"])]);
    }

    #[test]
    fn invalid_utf8_outside_comments_is_an_error() {
        let mut lines = Lines::new(b"ok\nbad \xff\n");
        assert!(lines.next().unwrap().is_ok());
        let err = lines.next().unwrap().err().unwrap();
        assert!(err.message.starts_with("line 2:"), "{err}");
    }
}
