//! An error and its causes on one line, outermost first, joined by ": ",
//! for the places that keep an error as text (a summary's event, an
//! exception's message, an `EnvError`'s description).

/// `error` and every cause below it, as one line.
///
/// ```
/// let io = std::io::Error::other("disk full");
/// assert_eq!(blimp_core::error_chain(&io), "disk full");
/// ```
pub fn error_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}
