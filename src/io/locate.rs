//! Where in a YAML file a field is: an index from field paths (`phases[1].dynamics.v`) to
//! 1-based line and column, built from saphyr-parser's event stream. Used to point validation
//! errors at the offending value.

use saphyr_parser::{Event, Parser};
use std::collections::HashMap;

/// Line and column (both 1-based) of every node, by path.
#[derive(Debug, Default, Clone)]
pub struct Locator {
    values: HashMap<String, (usize, usize)>,
    keys: HashMap<String, (usize, usize)>,
    duplicate: Option<(String, (usize, usize))>,
    /// Every key that occurs twice in one mapping: the positions of its second and first
    /// occurrence.
    repeated: HashMap<String, ((usize, usize), (usize, usize))>,
    too_deep: Option<(usize, usize)>,
}

/// Deepest nesting of YAML collections accepted in problem and model files (real files nest
/// fewer than ten levels). Deeper input is refused before the YAML deserializer sees it: its
/// scanner takes time quadratic in the depth of flow collections (100 000 nested `[` took 80 s).
pub const MAX_DEPTH: usize = 100;

enum Frame {
    Map { path: String, key: Option<String> },
    Seq { path: String, index: usize },
}

fn child(path: &str, seg: &str) -> String {
    if path.is_empty() {
        seg.to_string()
    } else {
        format!("{path}.{seg}")
    }
}

impl Locator {
    /// Index `src`. Malformed YAML gives an index of what was read before the error (the
    /// deserializer reports the syntax error itself).
    pub fn new(src: &str) -> Locator {
        let mut loc = Locator::default();
        let mut stack: Vec<Frame> = Vec::new();
        for ev in Parser::new_from_str(src) {
            let (ev, span) = match ev {
                Ok(e) => e,
                Err(e) => {
                    // the scanner's own limit (256 nested flow collections)
                    if e.info().contains("recursion limit") {
                        loc.too_deep = Some((e.marker().line(), e.marker().col() + 1));
                    }
                    break;
                }
            };
            let pos = (span.start.line(), span.start.col() + 1);
            // The path of the node this event starts, if it is a value (not a key).
            let mut node_path: Option<String> = None;
            let mut is_key = false;
            match stack.last_mut() {
                Some(Frame::Map { path, key }) => match key {
                    None => is_key = true,
                    Some(k) => node_path = Some(child(path, k)),
                },
                Some(Frame::Seq { path, index }) => {
                    node_path = Some(format!("{path}[{index}]"));
                }
                None => node_path = Some(String::new()),
            }
            let starts_node = matches!(
                ev,
                Event::Scalar(..)
                    | Event::MappingStart(..)
                    | Event::SequenceStart(..)
                    | Event::Alias(_)
            );
            if starts_node {
                if is_key {
                    if let Event::Scalar(s, ..) = &ev {
                        if let Some(Frame::Map { path, key }) = stack.last_mut() {
                            let p = child(path, s);
                            let simple = !p.split(['.', '[']).any(|seg| seg.starts_with('?'));
                            let before = loc.keys.insert(p.clone(), pos);
                            if let Some(first) = before {
                                loc.repeated.entry(p.clone()).or_insert((pos, first));
                            }
                            if before.is_some() && simple && s != "<<" && loc.duplicate.is_none() {
                                loc.duplicate = Some((p, pos));
                            }
                            *key = Some(s.to_string());
                        }
                    } else if let Some(Frame::Map { key, .. }) = stack.last_mut() {
                        *key = Some("?".into());
                    }
                } else if let Some(p) = &node_path {
                    loc.values.entry(p.clone()).or_insert(pos);
                }
            }
            if matches!(ev, Event::MappingStart(..) | Event::SequenceStart(..))
                && stack.len() >= MAX_DEPTH
            {
                loc.too_deep = Some(pos);
                break;
            }
            match ev {
                Event::MappingStart(..) if !is_key => stack.push(Frame::Map {
                    path: node_path.clone().unwrap_or_default(),
                    key: None,
                }),
                Event::SequenceStart(..) if !is_key => stack.push(Frame::Seq {
                    path: node_path.clone().unwrap_or_default(),
                    index: 0,
                }),
                Event::MappingStart(..) | Event::SequenceStart(..) => stack.push(Frame::Map {
                    path: "?".into(),
                    key: None,
                }),
                Event::MappingEnd | Event::SequenceEnd => {
                    stack.pop();
                    Self::advance(&mut stack);
                }
                Event::Scalar(..) | Event::Alias(_) if !is_key => Self::advance(&mut stack),
                _ => {}
            }
        }
        loc
    }

    /// Where the nesting of `src` first goes deeper than [`MAX_DEPTH`] (see
    /// [`Locator::too_deep`]), from the parser's events alone: the check for a large file
    /// whose index is built only when there is an error to place.
    pub fn nesting_too_deep(src: &str) -> Option<(usize, usize)> {
        let mut depth = 0usize;
        for ev in Parser::new_from_str(src) {
            match ev {
                Ok((Event::MappingStart(..) | Event::SequenceStart(..), span)) => {
                    if depth >= MAX_DEPTH {
                        return Some((span.start.line(), span.start.col() + 1));
                    }
                    depth += 1;
                }
                Ok((Event::MappingEnd | Event::SequenceEnd, _)) => depth = depth.saturating_sub(1),
                Ok(_) => {}
                Err(e) => {
                    if e.info().contains("recursion limit") {
                        return Some((e.marker().line(), e.marker().col() + 1));
                    }
                    return None;
                }
            }
        }
        None
    }

    fn advance(stack: &mut [Frame]) {
        match stack.last_mut() {
            Some(Frame::Map { key, .. }) => *key = None,
            Some(Frame::Seq { index, .. }) => *index += 1,
            None => {}
        }
    }

    /// Position of the value at `path`, or of the nearest enclosing node that exists.
    pub fn find(&self, path: &str) -> (usize, usize) {
        let mut p = path.to_string();
        loop {
            if let Some(&v) = self.values.get(&p) {
                return v;
            }
            if let Some(&v) = self.keys.get(&p) {
                return v;
            }
            match p.rfind(['.', '[']) {
                Some(i) => p.truncate(i),
                None => return self.values.get("").copied().unwrap_or((1, 1)),
            }
        }
    }

    /// The first key that occurs twice in the same mapping: its path and the position of the
    /// second occurrence. (serde rejects duplicate struct fields itself, but a map such as
    /// `dynamics` would silently keep the last value.)
    pub fn duplicate_key(&self) -> Option<(&str, (usize, usize))> {
        self.duplicate.as_ref().map(|(p, pos)| (p.as_str(), *pos))
    }

    /// If the key `path` occurs twice in its mapping: the positions of its second and its first
    /// occurrence.
    pub fn repeated_key(&self, path: &str) -> Option<((usize, usize), (usize, usize))> {
        self.repeated.get(path).copied()
    }

    /// The path of the last key read at or before `line` and `column` (the field a syntax
    /// error there is in), if the index reached one.
    pub fn key_before(&self, line: usize, column: usize) -> Option<&str> {
        self.keys
            .iter()
            .filter(|(_, &pos)| pos <= (line, column))
            .max_by_key(|(_, &pos)| pos)
            .map(|(p, _)| p.as_str())
    }

    /// Where the nesting first went deeper than [`MAX_DEPTH`], if it did (the index then
    /// covers only what came before).
    pub fn too_deep(&self) -> Option<(usize, usize)> {
        self.too_deep
    }

    /// Position of the key of `path` (falls back to `find`).
    pub fn find_key(&self, path: &str) -> (usize, usize) {
        self.keys
            .get(path)
            .copied()
            .unwrap_or_else(|| self.find(path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_of_block_and_flow_nodes() {
        let src = "name: a\nphases:\n  - t0: 0\n    states:\n      - {name: x, lower: 1}\n      - name: y\n        upper: 2\n    dynamics:\n      x: \"v\"\n";
        let l = Locator::new(src);
        assert_eq!(l.find("name"), (1, 7));
        assert_eq!(l.find("phases[0].t0"), (3, 9));
        assert_eq!(l.find("phases[0].states[0].lower"), (5, 26));
        assert_eq!(l.find("phases[0].states[1].upper"), (7, 16));
        assert_eq!(l.find("phases[0].dynamics.x"), (9, 10));
        assert_eq!(l.find_key("phases[0].dynamics.x"), (9, 7));
        // a missing leaf falls back to its parent
        assert_eq!(l.find("phases[0].states[1].guess"), (6, 9));
        assert_eq!(l.duplicate_key(), None);
    }

    #[test]
    fn duplicate_keys() {
        let l = Locator::new("a:\n  x: 1\n  y: 2\n  x: 3\nb: [{x: 1}, {x: 2}]\n");
        assert_eq!(l.duplicate_key(), Some(("a.x", (4, 3))));
        assert_eq!(l.repeated_key("a.x"), Some(((4, 3), (2, 3))));
        assert_eq!(l.repeated_key("a.y"), None);
        assert_eq!(l.repeated_key("b[0].x"), None);
    }

    #[test]
    fn the_key_before_a_position() {
        let l = Locator::new("name: a\nphases:\n  - {t0: 0, tf: 1}\n");
        assert_eq!(l.key_before(1, 7), Some("name"));
        assert_eq!(l.key_before(3, 12), Some("phases[0].t0"));
        assert_eq!(l.key_before(3, 17), Some("phases[0].tf"));
        assert_eq!(l.key_before(3, 3), Some("phases"));
        assert_eq!(l.key_before(1, 1), Some("name"));
        assert_eq!(Locator::new("\n\nname: a").key_before(1, 1), None);
    }
}
