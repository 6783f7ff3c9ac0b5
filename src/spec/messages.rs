//! Plain words for the messages of the YAML reader and of serde: Rust type names (`expected
//! struct ProblemSpec`, `expected usize`) and the parser's terse syntax errors become what a
//! newcomer reads, with the original text kept in parentheses where it helps a search.

/// The problem's top-level fields, for a file that is not a map.
const PROBLEM_FIELDS: &str = "a map of the problem's fields (name, phases, objective, ...)";

/// The largest finite 64-bit float, as the messages give it.
const F64_RANGE: &str = "|x| ≤ 1.8e308";

/// serde's `invalid type: X, expected Y` (and `invalid value: ...`) as `got X, expected Y`,
/// with Rust type names in words; `expected Y` of other messages (`invalid length 3, expected
/// ...`) and untagged enums likewise. A number too large for a 64-bit float (which the YAML
/// reader leaves as a string) is said to be out of range. Other messages are returned as they
/// are.
pub fn plain_serde_message(msg: &str) -> String {
    if let Some(e) = msg.strip_prefix("data did not match any variant of untagged enum ") {
        return match untagged_enum(e.trim()) {
            Some(words) => format!("expected {words}"),
            None => msg.to_string(),
        };
    }
    let body = msg
        .strip_prefix("invalid type: ")
        .or_else(|| msg.strip_prefix("invalid value: "));
    let Some(body) = body else {
        return match msg.rsplit_once(", expected ") {
            Some((head, e)) => format!("{head}, expected {}", plain_expected(e)),
            None => msg.to_string(),
        };
    };
    let Some((got, expected)) = body.rsplit_once(", expected ") else {
        return msg.to_string();
    };
    if let Some(n) = overflowing_number(got) {
        return format!("the number {n} is out of the range of a 64-bit float ({F64_RANGE})");
    }
    if got.ends_with(" as u128") || got.ends_with(" as i128") {
        return format!(
            "got {}, which is too large, expected {}",
            plain_got(got),
            plain_expected(expected)
        );
    }
    format!(
        "got {}, expected {}",
        plain_got(got),
        plain_expected(expected)
    )
}

/// What a Rust type or serde expectation means in the file.
fn plain_expected(e: &str) -> String {
    let words = match e {
        "struct ProblemSpec" => PROBLEM_FIELDS,
        "usize" | "u64" | "u128" => "a whole number ≥ 0",
        "u32" => "a whole number from 0 to 4294967295",
        "u16" => "a whole number from 0 to 65535",
        "u8" => "a whole number from 0 to 255",
        "i64" | "isize" | "i128" => "a whole number",
        "i32" => "a whole number from -2147483648 to 2147483647",
        "f64" | "f32" => "a number",
        "a sequence" => "a list",
        "a boolean" => "true or false",
        _ if e.starts_with("struct ") => "a map",
        _ if e.starts_with("enum ") => "one of the allowed names",
        _ => e,
    };
    words.to_string()
}

/// The words for serde's description of what the file has (`integer `-3``, `sequence`).
fn plain_got(u: &str) -> String {
    // `integer `N``, also `integer `N` as u128` (beyond 64 bits)
    for kind in ["integer `", "floating point `", "boolean `", "character `"] {
        if let Some((v, _)) = u.strip_prefix(kind).and_then(|r| r.split_once('`')) {
            return v.to_string();
        }
    }
    if let Some(s) = u.strip_prefix("string ") {
        return format!("the text {s}");
    }
    match u {
        "sequence" => "a list".into(),
        "map" => "a map".into(),
        "unit value" => "an empty value".into(),
        _ => u.to_string(),
    }
}

/// `string "1e400"`: a number literal beyond the range of f64 (the reader keeps it as text).
fn overflowing_number(got: &str) -> Option<&str> {
    let s = got.strip_prefix("string \"")?.strip_suffix('"')?;
    let looks_numeric = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_digit() || "+-.eE_".contains(c))
        && s.chars().any(|c| c.is_ascii_digit());
    let v: f64 = s.replace('_', "").parse().ok()?;
    (looks_numeric && v.is_infinite()).then_some(s)
}

/// What the untagged enums of the problem file accept.
fn untagged_enum(name: &str) -> Option<&'static str> {
    Some(match name {
        "GuessSpec" => "a number or a list of numbers",
        "NumExpr" => "a number or a constant expression such as `pi/2`",
        "TrackedVars" => "a list of names or a map of name to `{signal, scale, warn_rms}`",
        "SpacingRepr" => "`uniform`, `{clustered: beta}` or `{fractions: [...]}`",
        _ => return None,
    })
}

/// A YAML syntax error of the reader (`problem, context` with the marks removed) in plain words,
/// with the reader's text in parentheses; `at` is the character at the error's position. An
/// unknown message is returned as it is.
pub fn plain_syntax_message(raw: &str, at: Option<char>) -> String {
    let explain = syntax_explanation(raw, at);
    match explain {
        Some(words) => format!("{words} ({raw})"),
        None => raw.to_string(),
    }
}

fn syntax_explanation(raw: &str, at: Option<char>) -> Option<&'static str> {
    let has = |s: &str| raw.contains(s);
    Some(if at == Some('\t') || has("tab character") {
        "a tab: YAML indentation must use spaces"
    } else if has("mapping values are not allowed in this context") {
        "a `key: value` cannot follow another key on the same line; put the nested map on its \
         own indented lines or quote the value"
    } else if has("block sequence entries are not allowed in this context") {
        "a `- item` cannot follow a key on the same line; start the list on its own indented \
         lines"
    } else if has("while scanning a quoted scalar") {
        "a quoted text is not closed: add the closing quote"
    } else if has("did not find expected ',' or '}'") {
        "a `{...}` map is not closed, or a comma is missing between its entries"
    } else if has("did not find expected ',' or ']'") {
        "a `[...]` list is not closed, or a comma is missing between its items"
    } else if has("while parsing a flow") && has("did not find expected node content") {
        "a `[...]` list or `{...}` map is not closed, or a value is missing in it"
    } else if has("did not find expected key") {
        "this line is indented differently from the keys of its map; keys of one map start in \
         the same column"
    } else if has("did not find expected '-' indicator") {
        "this line is indented differently from the items of its list; the `- ` of one list \
         start in the same column"
    } else if has("could not find expected ':'") {
        "a key needs a `:` after it (or quote the text)"
    } else if has("found unknown escape character") {
        "unknown `\\` escape in a double-quoted text; write `\\\\` or use single quotes"
    } else if has("found character that cannot start any token") {
        "this character cannot start a value; quote the value"
    } else if has("found undefined tag handle") || has("did not find expected tag URI") {
        "a `!` starts a YAML tag here; quote the value"
    } else {
        return None;
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rust_type_names_become_words() {
        assert_eq!(
            plain_serde_message("invalid type: sequence, expected struct ProblemSpec"),
            "got a list, expected a map of the problem's fields (name, phases, objective, ...)"
        );
        assert_eq!(
            plain_serde_message("invalid type: integer `-3`, expected usize"),
            "got -3, expected a whole number ≥ 0"
        );
        assert_eq!(
            plain_serde_message("invalid type: string \"abc\", expected f64"),
            "got the text \"abc\", expected a number"
        );
        assert_eq!(
            plain_serde_message(
                "invalid type: integer `99999999999999999999999` as u128, expected usize"
            ),
            "got 99999999999999999999999, which is too large, expected a whole number ≥ 0"
        );
        assert_eq!(
            plain_serde_message("invalid type: floating point `1.5`, expected i64"),
            "got 1.5, expected a whole number"
        );
        assert_eq!(
            plain_serde_message("invalid type: map, expected struct MeshSpec"),
            "got a map, expected a map"
        );
        assert_eq!(
            plain_serde_message("invalid type: string \"x\", expected a sequence"),
            "got the text \"x\", expected a list"
        );
        assert_eq!(
            plain_serde_message("invalid value: integer `5000000000`, expected i32"),
            "got 5000000000, expected a whole number from -2147483648 to 2147483647"
        );
        assert_eq!(
            plain_serde_message("invalid type: unit value, expected a boolean"),
            "got an empty value, expected true or false"
        );
        assert_eq!(
            plain_serde_message("invalid length 3, expected an array of length 2"),
            "invalid length 3, expected an array of length 2"
        );
        assert_eq!(
            plain_serde_message("data did not match any variant of untagged enum GuessSpec"),
            "expected a number or a list of numbers"
        );
        // the expectations the crate writes itself are kept
        assert_eq!(
            plain_serde_message(
                "invalid type: string \"zero\", expected a number (fixed value) or a map {lower, upper}"
            ),
            "got the text \"zero\", expected a number (fixed value) or a map {lower, upper}"
        );
        assert_eq!(
            plain_serde_message("missing field `t0`"),
            "missing field `t0`"
        );
    }

    #[test]
    fn numbers_beyond_f64_are_out_of_range() {
        for n in ["1e400", "-1e400", "1.5E+309"] {
            assert_eq!(
                plain_serde_message(&format!(
                    "invalid type: string \"{n}\", expected a number (fixed value) or a map {{lower, upper}}"
                )),
                format!("the number {n} is out of the range of a 64-bit float (|x| ≤ 1.8e308)")
            );
        }
        // text that only parses as infinity is not a number literal
        assert_eq!(
            plain_serde_message("invalid type: string \"inf\", expected f64"),
            "got the text \"inf\", expected a number"
        );
        assert_eq!(
            plain_serde_message("invalid type: string \"1e3x\", expected f64"),
            "got the text \"1e3x\", expected a number"
        );
    }

    #[test]
    fn syntax_errors_are_explained() {
        let m = plain_syntax_message("mapping values are not allowed in this context", None);
        assert!(
            m.starts_with("a `key: value` cannot follow another key on the same line")
                && m.ends_with("(mapping values are not allowed in this context)"),
            "{m}"
        );
        let m = plain_syntax_message("found character that cannot start any token", Some('\t'));
        assert_eq!(
            m,
            "a tab: YAML indentation must use spaces (found character that cannot start any token)"
        );
        let m = plain_syntax_message(
            "found unexpected end of stream, while scanning a quoted scalar",
            None,
        );
        assert!(m.starts_with("a quoted text is not closed"), "{m}");
        let m = plain_syntax_message(
            "did not find expected ',' or '}', while parsing a flow mapping",
            None,
        );
        assert!(m.starts_with("a `{...}` map is not closed"), "{m}");
        assert_eq!(plain_syntax_message("something new", None), "something new");
    }
}
