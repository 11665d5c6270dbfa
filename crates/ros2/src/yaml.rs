//! The YAML of ROS 2's parameter files and `domain_bridge` files, read into a small tree.
//!
//! Built here over yaml-rust2's event parser rather than its `YamlLoader` because these files
//! come from users and launch tools: the tree is built with an explicit stack and a depth
//! limit (a loader that recurses overflows the stack on a file of nested `- `), aliases are
//! refused (an alias is copied in full, so ten levels of ten fit "a billion laughs" in 500
//! bytes), and a scalar keeps whether it was quoted, so that plain ones can be typed by rcl's
//! rules (YAML 1.1 booleans, octal `0...`), which YAML 1.2 loaders do not follow.

use yaml_rust2::parser::{Event, Parser};
use yaml_rust2::scanner::{Marker, TScalarStyle};

/// The deepest nesting of maps and sequences read.
pub const MAX_DEPTH: usize = aeroswarm_types::limits::MAX_YAML_DEPTH;

/// A node of the tree.
#[derive(Debug, Clone, PartialEq)]
pub enum Node {
    /// A map with its keys in file order, each with the line and column of its value.
    Map(Vec<(String, Node, (usize, usize))>),
    /// A sequence.
    Seq(Vec<Node>),
    /// A scalar: its text and whether it was plain (not quoted nor a block).
    Scalar(String, bool),
}

impl Node {
    /// The value of `key` in a map.
    pub fn get(&self, key: &str) -> Option<&Node> {
        match self {
            Node::Map(m) => m.iter().find(|(k, _, _)| k == key).map(|(_, v, _)| v),
            _ => None,
        }
    }

    /// A scalar's text.
    pub fn text(&self) -> Option<&str> {
        match self {
            Node::Scalar(s, _) => Some(s),
            _ => None,
        }
    }
}

/// Where and why a file is not readable YAML.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{line}:{col}: {why}")]
pub struct YamlError {
    /// Line (1-based).
    pub line: usize,
    /// Column (1-based).
    pub col: usize,
    /// What is wrong.
    pub why: String,
}

fn at(m: Marker, why: impl Into<String>) -> YamlError {
    YamlError {
        line: m.line(),
        col: m.col() + 1,
        why: why.into(),
    }
}

/// A container being filled.
enum Open {
    Map(
        Vec<(String, Node, (usize, usize))>,
        Option<(String, (usize, usize))>,
    ),
    Seq(Vec<Node>),
}

/// The documents of `text`.
pub fn parse(text: &str) -> Result<Vec<Node>, YamlError> {
    let mut parser = Parser::new_from_str(text);
    let mut docs = Vec::new();
    let mut stack: Vec<Open> = Vec::new();
    loop {
        let (ev, mark) = parser.next_token().map_err(|e| at(*e.marker(), e.info()))?;
        let done = match ev {
            Event::StreamEnd => break,
            Event::Nothing | Event::StreamStart | Event::DocumentStart | Event::DocumentEnd => {
                continue;
            }
            Event::Alias(_) => return Err(at(mark, "aliases (*name) are not allowed here")),
            Event::Scalar(s, style, _, _) => Some(Node::Scalar(s, style == TScalarStyle::Plain)),
            Event::SequenceStart(..) | Event::MappingStart(..) => {
                if stack.len() >= MAX_DEPTH {
                    return Err(at(mark, format!("nested deeper than {MAX_DEPTH} levels")));
                }
                stack.push(if matches!(ev, Event::SequenceStart(..)) {
                    Open::Seq(Vec::new())
                } else {
                    Open::Map(Vec::new(), None)
                });
                None
            }
            Event::SequenceEnd | Event::MappingEnd => Some(match stack.pop() {
                Some(Open::Seq(v)) => Node::Seq(v),
                Some(Open::Map(m, _)) => Node::Map(m),
                None => return Err(at(mark, "unbalanced end")),
            }),
        };
        let Some(node) = done else { continue };
        match stack.last_mut() {
            None => docs.push(node),
            Some(Open::Seq(v)) => v.push(node),
            Some(Open::Map(m, key)) => match key.take() {
                Some((k, pos)) => {
                    if m.iter().any(|(e, _, _)| *e == k) {
                        return Err(at(mark, format!("`{k}` is given twice")));
                    }
                    m.push((k, node, pos));
                }
                None => match node {
                    Node::Scalar(k, _) => *key = Some((k, (mark.line(), mark.col() + 1))),
                    _ => return Err(at(mark, "a key must be a name, not a map or a list")),
                },
            },
        }
    }
    Ok(docs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_lists_and_scalar_styles() {
        let d = parse("a:\n  b: [1, 'x']\n  c: yes\n").unwrap();
        let b = d[0].get("a").unwrap().get("b").unwrap();
        assert_eq!(
            *b,
            Node::Seq(vec![
                Node::Scalar("1".into(), true),
                Node::Scalar("x".into(), false)
            ])
        );
        assert_eq!(d[0].get("a").unwrap().get("c").unwrap().text(), Some("yes"));
    }

    #[test]
    fn hostile_yaml_is_refused_with_where() {
        let deep = format!("a: {}1{}\n", "[".repeat(40), "]".repeat(40));
        let deep_block = format!(
            "rate:\n{}",
            (0..20_000)
                .map(|i| format!("{}- \n", " ".repeat(i % 2)))
                .collect::<String>()
        );
        let laughs = "a: &a [x, x]\nb: &b [*a, *a]\n";
        for (text, want) in [
            (deep.as_str(), "deeper than 32"),
            (laughs, "aliases"),
            ("a: 1\na: 2\n", "given twice"),
            ("? [1]\n: 2\n", "a key must be a name"),
            ("a: [1\n", "2:1"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
        // Never a stack overflow, whatever the file (an error or a tree, not a crash).
        let _ = parse(&deep_block);
        let top = "- ".repeat(50_000);
        assert!(parse(&top).is_err());
    }
}
