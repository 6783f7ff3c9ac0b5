//! Lexer and recursive-descent parser.

use super::{ExprError, ExprErrorKind, MAX_HEIGHT, MAX_NESTING, MAX_SOURCE_LEN};

/// A half-open byte range `start..end` into the source text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }

    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }
}

/// Binary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

impl BinOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
        }
    }
}

/// Parsed expression. Every node carries the byte span of the text it was parsed from.
/// Unary plus leaves no node (it is the identity).
#[derive(Debug, Clone, PartialEq)]
pub enum Ast {
    Number {
        value: f64,
        span: Span,
    },
    /// A (possibly dotted) identifier such as `x`, `p1.final`, `burn1.tf`.
    Ident {
        name: String,
        span: Span,
    },
    /// Unary minus.
    Neg {
        operand: Box<Ast>,
        span: Span,
    },
    Binary {
        op: BinOp,
        lhs: Box<Ast>,
        rhs: Box<Ast>,
        span: Span,
    },
    /// `name(args...)`; `name_span` covers the name only, `span` the whole call.
    Call {
        name: String,
        name_span: Span,
        args: Vec<Ast>,
        span: Span,
    },
}

impl Ast {
    pub fn span(&self) -> Span {
        match self {
            Ast::Number { span, .. }
            | Ast::Ident { span, .. }
            | Ast::Neg { span, .. }
            | Ast::Binary { span, .. }
            | Ast::Call { span, .. } => *span,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Ident(String),
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    LParen,
    RParen,
    Comma,
    Eof,
}

impl Tok {
    fn describe(&self, src: &str, span: Span) -> String {
        match self {
            Tok::Eof => "end of input".to_string(),
            Tok::Num(_) => format!("number '{}'", &src[span.start..span.end]),
            Tok::Ident(name) => format!("identifier '{name}'"),
            _ => format!("'{}'", &src[span.start..span.end]),
        }
    }
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    span: Span,
}

fn syntax(span: Span, message: impl Into<String>) -> ExprError {
    ExprError::new(ExprErrorKind::Syntax, span, message)
}

fn is_ident_start(b: u8) -> bool {
    b.is_ascii_alphabetic() || b == b'_'
}

fn is_ident_char(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

fn lex(src: &str) -> Result<Vec<Token>, ExprError> {
    let bytes = src.as_bytes();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        let start = i;
        let single = |tok| Token {
            tok,
            span: Span::new(start, start + 1),
        };
        match b {
            b' ' | b'\t' | b'\n' | b'\r' => {
                i += 1;
                continue;
            }
            b'+' => toks.push(single(Tok::Plus)),
            b'-' => toks.push(single(Tok::Minus)),
            b'*' => toks.push(single(Tok::Star)),
            b'/' => toks.push(single(Tok::Slash)),
            b'^' => toks.push(single(Tok::Caret)),
            b'(' => toks.push(single(Tok::LParen)),
            b')' => toks.push(single(Tok::RParen)),
            b',' => toks.push(single(Tok::Comma)),
            b'0'..=b'9' | b'.' if b != b'.' || bytes.get(i + 1).is_some_and(u8::is_ascii_digit) => {
                while i < bytes.len() && bytes[i].is_ascii_digit() {
                    i += 1;
                }
                if i < bytes.len() && bytes[i] == b'.' {
                    i += 1;
                    while i < bytes.len() && bytes[i].is_ascii_digit() {
                        i += 1;
                    }
                }
                if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
                    let mut j = i + 1;
                    if j < bytes.len() && (bytes[j] == b'+' || bytes[j] == b'-') {
                        j += 1;
                    }
                    if j < bytes.len() && bytes[j].is_ascii_digit() {
                        while j < bytes.len() && bytes[j].is_ascii_digit() {
                            j += 1;
                        }
                        i = j;
                    } else {
                        return Err(syntax(
                            Span::new(start, j),
                            format!(
                                "malformed number '{}': exponent has no digits",
                                &src[start..j]
                            ),
                        ));
                    }
                }
                let span = Span::new(start, i);
                let text = &src[start..i];
                let value: f64 = text
                    .parse()
                    .map_err(|_| syntax(span, format!("malformed number '{text}'")))?;
                if !value.is_finite() {
                    return Err(syntax(span, format!("number '{text}' is out of range")));
                }
                toks.push(Token {
                    tok: Tok::Num(value),
                    span,
                });
                continue;
            }
            _ if is_ident_start(b) => {
                loop {
                    while i < bytes.len() && is_ident_char(bytes[i]) {
                        i += 1;
                    }
                    if i + 1 < bytes.len() && bytes[i] == b'.' && is_ident_start(bytes[i + 1]) {
                        i += 1;
                    } else {
                        break;
                    }
                }
                toks.push(Token {
                    tok: Tok::Ident(src[start..i].to_string()),
                    span: Span::new(start, i),
                });
                continue;
            }
            _ => {
                let ch = src[start..].chars().next().unwrap_or('?');
                return Err(syntax(
                    Span::new(start, start + ch.len_utf8()),
                    format!("unexpected character '{ch}'"),
                ));
            }
        }
        i += 1;
    }
    toks.push(Token {
        tok: Tok::Eof,
        span: Span::new(src.len(), src.len()),
    });
    Ok(toks)
}

/// Parse one expression. The whole input must be consumed.
pub fn parse(src: &str) -> Result<Ast, ExprError> {
    if src.len() > MAX_SOURCE_LEN {
        return Err(ExprError::new(
            ExprErrorKind::Other,
            Span::new(MAX_SOURCE_LEN, src.len()),
            format!(
                "expression too long ({} bytes, at most {MAX_SOURCE_LEN} allowed)",
                src.len()
            ),
        ));
    }
    let toks = lex(src)?;
    if toks.len() == 1 {
        return Err(syntax(Span::new(0, src.len()), "empty expression"));
    }
    let mut p = Parser {
        src,
        toks,
        pos: 0,
        depth: 0,
    };
    let (ast, _) = p.expr()?;
    let t = p.peek();
    match t.tok {
        Tok::Eof => Ok(ast),
        Tok::RParen => Err(syntax(
            t.span,
            "unbalanced parentheses: ')' without matching '('",
        )),
        _ => Err(syntax(
            t.span,
            format!(
                "unexpected {} after a complete expression (missing operator?)",
                t.tok.describe(src, t.span)
            ),
        )),
    }
}

struct Parser<'s> {
    src: &'s str,
    toks: Vec<Token>,
    pos: usize,
    depth: usize,
}

/// A parsed node and the height of its tree.
type PResult = Result<(Ast, usize), ExprError>;

impl Parser<'_> {
    fn peek(&self) -> &Token {
        &self.toks[self.pos]
    }

    fn bump(&mut self) -> Token {
        let t = self.toks[self.pos].clone();
        if t.tok != Tok::Eof {
            self.pos += 1;
        }
        t
    }

    fn describe(&self, t: &Token) -> String {
        t.tok.describe(self.src, t.span)
    }

    fn height(h: usize, span: Span) -> Result<usize, ExprError> {
        if h > MAX_HEIGHT {
            Err(syntax(
                span,
                format!("expression too deeply nested (more than {MAX_HEIGHT} operator levels)"),
            ))
        } else {
            Ok(h)
        }
    }

    fn binary(lhs: (Ast, usize), op: BinOp, rhs: (Ast, usize)) -> PResult {
        let span = lhs.0.span().to(rhs.0.span());
        let h = Self::height(lhs.1.max(rhs.1) + 1, span)?;
        Ok((
            Ast::Binary {
                op,
                lhs: Box::new(lhs.0),
                rhs: Box::new(rhs.0),
                span,
            },
            h,
        ))
    }

    fn expr(&mut self) -> PResult {
        let mut lhs = self.term()?;
        loop {
            let op = match self.peek().tok {
                Tok::Plus => BinOp::Add,
                Tok::Minus => BinOp::Sub,
                _ => return Ok(lhs),
            };
            self.bump();
            let rhs = self.term()?;
            lhs = Self::binary(lhs, op, rhs)?;
        }
    }

    fn term(&mut self) -> PResult {
        let mut lhs = self.unary()?;
        loop {
            let op = match self.peek().tok {
                Tok::Star => BinOp::Mul,
                Tok::Slash => BinOp::Div,
                _ => return Ok(lhs),
            };
            self.bump();
            let rhs = self.unary()?;
            lhs = Self::binary(lhs, op, rhs)?;
        }
    }

    /// Every recursion of the parser passes through here, so the nesting guard lives here.
    fn unary(&mut self) -> PResult {
        if self.depth >= MAX_NESTING {
            return Err(syntax(
                self.peek().span,
                format!("expression nested too deeply (more than {MAX_NESTING} levels)"),
            ));
        }
        self.depth += 1;
        let r = self.unary_inner();
        self.depth -= 1;
        r
    }

    fn unary_inner(&mut self) -> PResult {
        match self.peek().tok {
            Tok::Minus => {
                let t = self.bump();
                let (operand, h) = self.unary()?;
                let span = t.span.to(operand.span());
                let h = Self::height(h + 1, span)?;
                Ok((
                    Ast::Neg {
                        operand: Box::new(operand),
                        span,
                    },
                    h,
                ))
            }
            Tok::Plus => {
                self.bump();
                self.unary()
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> PResult {
        let base = self.primary()?;
        if self.peek().tok == Tok::Caret {
            self.bump();
            let exponent = self.unary()?;
            Self::binary(base, BinOp::Pow, exponent)
        } else {
            Ok(base)
        }
    }

    fn primary(&mut self) -> PResult {
        let t = self.bump();
        match t.tok {
            Tok::Num(value) => Ok((
                Ast::Number {
                    value,
                    span: t.span,
                },
                1,
            )),
            Tok::Ident(name) => {
                if self.peek().tok != Tok::LParen {
                    return Ok((Ast::Ident { name, span: t.span }, 1));
                }
                let open = self.bump();
                let mut args = Vec::new();
                let mut h = 0;
                if self.peek().tok == Tok::RParen {
                    let close = self.bump();
                    return Ok((
                        Ast::Call {
                            name,
                            name_span: t.span,
                            args,
                            span: t.span.to(close.span),
                        },
                        1,
                    ));
                }
                loop {
                    let (arg, ha) = self.expr()?;
                    h = h.max(ha);
                    args.push(arg);
                    let sep = self.bump();
                    match sep.tok {
                        Tok::Comma => continue,
                        Tok::RParen => {
                            let span = t.span.to(sep.span);
                            let h = Self::height(h + 1, span)?;
                            return Ok((
                                Ast::Call {
                                    name,
                                    name_span: t.span,
                                    args,
                                    span,
                                },
                                h,
                            ));
                        }
                        Tok::Eof => {
                            return Err(syntax(
                                sep.span,
                                format!(
                                    "unbalanced parentheses: '(' of the call to '{name}' at offset {} is never closed",
                                    open.span.start
                                ),
                            ))
                        }
                        _ => {
                            return Err(syntax(
                                sep.span,
                                format!(
                                    "expected ',' or ')' in the arguments of '{name}', found {}",
                                    self.describe(&sep)
                                ),
                            ))
                        }
                    }
                }
            }
            Tok::LParen => {
                let inner = self.expr()?;
                let close = self.bump();
                match close.tok {
                    Tok::RParen => Ok(inner),
                    Tok::Eof => Err(syntax(
                        t.span,
                        format!(
                            "unbalanced parentheses: '(' at offset {} is never closed",
                            t.span.start
                        ),
                    )),
                    _ => Err(syntax(
                        close.span,
                        format!("expected ')', found {}", self.describe(&close)),
                    )),
                }
            }
            Tok::RParen => Err(syntax(
                t.span,
                "expected an expression, found ')' (unbalanced parentheses?)",
            )),
            _ => Err(syntax(
                t.span,
                format!("expected an expression, found {}", self.describe(&t)),
            )),
        }
    }
}
