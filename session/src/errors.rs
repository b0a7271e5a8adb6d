//! Errors as the command line prints them: one line each, `error: ` and the chain of causes.

/// One line, whatever the error's messages contain.
pub fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The error's chain joined with `": "` (as `{:#}`), on one line, leaving out a cause whose
/// text the message before it already says (library errors that print their source, e.g.
/// `cannot create directory x: not a directory` followed by `Not a directory (os error 20)`).
pub fn error_line(e: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for cause in e.chain() {
        let text = one_line(&cause.to_string());
        let core = match text.find(" (os error ") {
            Some(i) => &text[..i],
            None => &text,
        };
        let said = parts
            .last()
            .is_some_and(|prev| prev.to_lowercase().contains(&core.to_lowercase()));
        if !said {
            parts.push(text);
        }
    }
    parts.join(": ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_line_joins_lines() {
        assert_eq!(one_line("a\n  b\tc "), "a b c");
    }

    #[test]
    fn error_line_drops_causes_already_said() {
        let io = std::io::Error::from(std::io::ErrorKind::NotADirectory);
        let e = anyhow::Error::new(io).context("cannot create directory x: not a directory");
        assert_eq!(error_line(&e), "cannot create directory x: not a directory");
        let e = anyhow::anyhow!("no such file").context("cannot read\na.png");
        assert_eq!(error_line(&e), "cannot read a.png: no such file");
    }
}
