//! Reading OpenSim's XML: elements by tag, numbers and vectors, with errors that name the file,
//! the line and column of the element and its path in the document
//! (`JointSet/CustomJoint[knee_r]/SpatialTransform/TransformAxis[rotation1]/axis`).

use crate::biomech::function::{Function, Spline};
use crate::spec::SpecError;
use roxmltree::{Document, Node};
use std::path::Path;

/// A parsed document and the file it came from.
pub(super) struct Xml<'a> {
    pub doc: Document<'a>,
    pub file: &'a Path,
}

/// An element.
pub(super) type El<'a> = Node<'a, 'a>;

impl<'a> Xml<'a> {
    /// Parses `src`; a syntax error names its line and column.
    pub fn parse(src: &'a str, file: &'a Path) -> Result<Xml<'a>, SpecError> {
        let doc = Document::parse(src).map_err(|e| {
            let p = e.pos();
            SpecError {
                file: file.to_path_buf(),
                line: p.row as usize,
                column: p.col as usize,
                path: String::new(),
                message: format!("not well-formed XML: {e}"),
            }
        })?;
        Ok(Xml { doc, file })
    }

    /// An error at element `n`.
    pub fn err(&self, n: El<'a>, message: impl Into<String>) -> SpecError {
        let p = self.doc.text_pos_at(n.range().start);
        SpecError {
            file: self.file.to_path_buf(),
            line: p.row as usize,
            column: p.col as usize,
            path: element_path(n),
            message: message.into(),
        }
    }

    /// The child element `tag` of `n`, which must exist.
    pub fn need(&self, n: El<'a>, tag: &str) -> Result<El<'a>, SpecError> {
        child(n, tag).ok_or_else(|| self.err(n, format!("missing element <{tag}>")))
    }

    /// The numbers in the text of `n`.
    pub fn numbers(&self, n: El<'a>) -> Result<Vec<f64>, SpecError> {
        text(n)
            .split_whitespace()
            .map(|t| {
                t.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| self.err(n, format!("`{t}` is not a finite number")))
            })
            .collect()
    }

    /// Exactly `N` numbers in child `tag` of `n`; `default` when the child is absent.
    pub fn array<const N: usize>(
        &self,
        n: El<'a>,
        tag: &str,
        default: Option<[f64; N]>,
    ) -> Result<[f64; N], SpecError> {
        let Some(c) = child(n, tag) else {
            return default.ok_or_else(|| self.err(n, format!("missing element <{tag}>")));
        };
        let v = self.numbers(c)?;
        v.try_into()
            .map_err(|v: Vec<f64>| self.err(c, format!("expected {N} numbers, found {}", v.len())))
    }

    /// One number in child `tag` of `n`; `default` when the child is absent.
    pub fn number(&self, n: El<'a>, tag: &str, default: Option<f64>) -> Result<f64, SpecError> {
        self.array::<1>(n, tag, default.map(|d| [d])).map(|[v]| v)
    }

    /// A boolean child (`true`/`false`); `default` when absent.
    pub fn flag(&self, n: El<'a>, tag: &str, default: bool) -> Result<bool, SpecError> {
        match child(n, tag) {
            None => Ok(default),
            Some(c) => match text(c).trim() {
                "true" => Ok(true),
                "false" => Ok(false),
                t => Err(self.err(c, format!("`{t}` is not true or false"))),
            },
        }
    }

    /// The function element `n` (its tag is the class).
    pub fn function(&self, n: El<'a>) -> Result<Function, SpecError> {
        let tag = n.tag_name().name();
        if tag == "function" || tag == "coupled_coordinates_function" {
            // a property wrapper around the function element (older files)
            let f = elements(n)
                .next()
                .ok_or_else(|| self.err(n, "an empty function"))?;
            return self.function(f);
        }
        let knots = || -> Result<(Vec<f64>, Vec<f64>), SpecError> {
            let x = self.numbers(self.need(n, "x")?)?;
            let y = self.numbers(self.need(n, "y")?)?;
            if x.len() != y.len() || x.is_empty() {
                return Err(self.err(n, format!("{} x and {} y values", x.len(), y.len())));
            }
            if x.windows(2).any(|w| w[1] < w[0]) {
                return Err(self.err(n, "x values must increase"));
            }
            Ok((x, y))
        };
        Ok(match tag {
            "Constant" => Function::Constant(self.number(n, "value", Some(0.0))?),
            "LinearFunction" => {
                let c = self.array::<2>(n, "coefficients", Some([1.0, 0.0]))?;
                Function::Linear {
                    slope: c[0],
                    intercept: c[1],
                }
            }
            "SimmSpline" | "NaturalCubicSpline" => {
                let (x, y) = knots()?;
                if x.len() == 1 {
                    Function::Constant(y[0])
                } else {
                    Function::Spline(Spline::simm(x, y).expect("two or more knots"))
                }
            }
            "PiecewiseLinearFunction" => {
                let (x, y) = knots()?;
                Function::PiecewiseLinear { x, y }
            }
            "PolynomialFunction" => {
                let c = match child(n, "coefficients") {
                    Some(c) => self.numbers(c)?,
                    None => vec![1.0],
                };
                Function::Polynomial(c)
            }
            "MultiplierFunction" => {
                let inner = self.need(n, "function")?;
                let f = elements(inner)
                    .next()
                    .ok_or_else(|| self.err(inner, "a MultiplierFunction without a function"))?;
                Function::Multiplier {
                    scale: self.number(n, "scale", Some(1.0))?,
                    inner: Box::new(self.function(f)?),
                }
            }
            other => {
                return Err(self.err(
                    n,
                    format!(
                        "function class {other} is not supported (Constant, LinearFunction, \
                         SimmSpline, NaturalCubicSpline, PiecewiseLinearFunction, \
                         PolynomialFunction and MultiplierFunction are)"
                    ),
                ))
            }
        })
    }

    /// The function held by `n` (the first element child whose tag is not in `skip`).
    pub fn function_in(&self, n: El<'a>, skip: &[&str]) -> Result<Option<Function>, SpecError> {
        match elements(n).find(|c| !skip.contains(&c.tag_name().name())) {
            Some(f) => self.function(f).map(Some),
            None => Ok(None),
        }
    }
}

/// The element children of `n`.
pub(super) fn elements<'a>(n: El<'a>) -> impl Iterator<Item = El<'a>> {
    n.children().filter(|c| c.is_element())
}

/// The first child element `tag` of `n`.
pub(super) fn child<'a>(n: El<'a>, tag: &str) -> Option<El<'a>> {
    elements(n).find(|c| c.tag_name().name() == tag)
}

/// The text of `n` (empty if none).
pub(super) fn text<'a>(n: El<'a>) -> &'a str {
    n.text().unwrap_or("")
}

/// The trimmed text of child `tag`, if present and not empty.
pub(super) fn child_text<'a>(n: El<'a>, tag: &str) -> Option<&'a str> {
    child(n, tag)
        .map(|c| text(c).trim())
        .filter(|t| !t.is_empty())
}

/// The `name` attribute (empty if none).
pub(super) fn name<'a>(n: El<'a>) -> &'a str {
    n.attribute("name").unwrap_or("")
}

/// The objects of set `tag` under `n` (`<tag><objects>…</objects></tag>`).
pub(super) fn set_objects<'a>(n: El<'a>, tag: &str) -> Vec<El<'a>> {
    child(n, tag)
        .and_then(|s| child(s, "objects"))
        .map(|o| elements(o).collect())
        .unwrap_or_default()
}

/// `Model/JointSet/CustomJoint[knee_r]/…`: tags from the model down, with names, skipping the
/// `objects` wrappers.
fn element_path(n: El<'_>) -> String {
    let mut parts: Vec<String> = n
        .ancestors()
        .filter(|a| a.is_element())
        .take_while(|a| a.tag_name().name() != "OpenSimDocument")
        .filter(|a| a.tag_name().name() != "objects")
        .map(|a| match a.attribute("name") {
            Some(nm) if !nm.is_empty() => format!("{}[{nm}]", a.tag_name().name()),
            _ => a.tag_name().name().to_string(),
        })
        .collect();
    parts.reverse();
    parts.join("/")
}
