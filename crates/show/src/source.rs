//! From a key path (`formations[2].pattern.radius`) back to a place in the TOML text.
//!
//! serde reports parse errors with spans, but the checks that run after parsing only know which
//! value is wrong. The document is parsed a second time with `toml_edit`, which keeps every
//! item's span, and the path is walked to the deepest item that exists.

use toml_edit::{Document, Item, Value};

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// Splits `a.b[2].c` into segments.
pub fn parse_path(path: &str) -> Vec<Seg> {
    let mut out = Vec::new();
    for part in path.split('.').filter(|p| !p.is_empty()) {
        let (name, rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !name.is_empty() {
            out.push(Seg::Key(name.to_string()));
        }
        for idx in rest.split('[').filter(|s| !s.is_empty()) {
            if let Ok(i) = idx.trim_end_matches(']').parse() {
                out.push(Seg::Index(i));
            }
        }
    }
    out
}

/// Spans of the TOML text, for pointing at values by key path.
pub struct TomlSpans {
    doc: Option<Document<String>>,
}

impl TomlSpans {
    /// Parses `text` for its spans (a text that does not parse yields no spans).
    pub fn new(text: &str) -> Self {
        TomlSpans {
            doc: Document::parse(text.to_string()).ok(),
        }
    }

    /// Byte offset of the value at `path`, or of its deepest existing ancestor.
    pub fn offset(&self, path: &str) -> Option<usize> {
        let doc = self.doc.as_ref()?;
        let mut best = None;
        let mut cur = Cursor::Item(doc.as_item());
        for seg in parse_path(path) {
            let next = match (cur, &seg) {
                (Cursor::Item(Item::Table(t)), Seg::Key(k)) => t.key(k).and_then(|key| {
                    best = key.span().map(|s| s.start).or(best);
                    t.get(k).map(Cursor::Item)
                }),
                (Cursor::Item(Item::Value(v)) | Cursor::Value(v), seg) => {
                    value_child(v, seg, &mut best)
                }
                (Cursor::Item(Item::ArrayOfTables(a)), Seg::Index(i)) => a.get(*i).map(|t| {
                    best = t.span().map(|s| s.start).or(best);
                    Cursor::Table(t)
                }),
                (Cursor::Table(t), Seg::Key(k)) => t.key(k).and_then(|key| {
                    best = key.span().map(|s| s.start).or(best);
                    t.get(k).map(Cursor::Item)
                }),
                _ => None,
            };
            match next {
                Some(c) => {
                    if let Some(s) = c.value_span() {
                        best = Some(s);
                    }
                    cur = c;
                }
                None => break,
            }
        }
        best
    }
}

#[derive(Clone, Copy)]
enum Cursor<'a> {
    Item(&'a Item),
    Value(&'a Value),
    Table(&'a toml_edit::Table),
}

impl Cursor<'_> {
    /// Start of a plain value (numbers, strings, arrays); tables point at their key instead.
    fn value_span(&self) -> Option<usize> {
        match *self {
            Cursor::Item(Item::Value(v)) | Cursor::Value(v) => v.span().map(|s| s.start),
            _ => None,
        }
    }
}

fn value_child<'a>(v: &'a Value, seg: &Seg, best: &mut Option<usize>) -> Option<Cursor<'a>> {
    match (v, seg) {
        (Value::InlineTable(t), Seg::Key(k)) => {
            if let Some((key, _)) = t.get_key_value(k) {
                *best = key.span().map(|s| s.start).or(*best);
            }
            t.get(k).map(Cursor::Value)
        }
        (Value::Array(a), Seg::Index(i)) => a.get(*i).map(Cursor::Value),
        _ => None,
    }
}

/// Looks for `key` written as a key (followed by `=`) inside `text[range]`; the offset of its first
/// character. Used to sharpen serde's "unknown field" errors, whose span covers the whole table.
pub fn find_key(text: &str, range: std::ops::Range<usize>, key: &str) -> Option<usize> {
    let hay = text.get(range.clone())?;
    let mut from = 0;
    while let Some(i) = hay[from..].find(key) {
        let at = from + i;
        let before_ok = at == 0
            || !hay[..at]
                .chars()
                .next_back()
                .is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '-');
        let after = hay[at + key.len()..].trim_start_matches([' ', '\t', '"']);
        if before_ok && (after.starts_with('=') || after.starts_with(':')) {
            return Some(range.start + at);
        }
        from = at + key.len();
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: &str = "version = 1\n[limits]\nmin_separation = -1\n[[formations]]\nname = \"a\"\n[[formations]]\npattern = { kind = \"circle\", radius = -3 }\n";

    #[test]
    fn paths_find_their_values() {
        let s = TomlSpans::new(T);
        let at = |p: &str| {
            let o = s.offset(p).unwrap();
            &T[o..o + 3]
        };
        assert_eq!(at("limits.min_separation"), "-1\n");
        assert_eq!(at("formations[1].pattern.radius"), "-3 ");
        // Missing keys fall back to the deepest existing ancestor.
        assert_eq!(at("formations[0].name.nope"), "\"a\"");
        assert_eq!(
            parse_path("a.b[2][3].c"),
            vec![
                Seg::Key("a".into()),
                Seg::Key("b".into()),
                Seg::Index(2),
                Seg::Index(3),
                Seg::Key("c".into())
            ]
        );
    }

    #[test]
    fn keys_are_found_as_keys() {
        let t = "radiusx = 1\nradius = 2";
        assert_eq!(find_key(t, 0..t.len(), "radius"), Some(12));
    }
}
