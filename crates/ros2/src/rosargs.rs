//! ROS 2 command-line arguments (`--ros-args ... [--]`), parsed by the rules of rcl
//! (`rcl/src/rcl/arguments.c`, `remap.c`, `node_resolve_name.c`) so that the nodes start from a
//! stock `ros2 launch` file as any ROS 2 node does: remapping (`-r [node:]from:=to`, `__node`,
//! `__ns`), parameters (`-p [node:]name:=value`, `--params-file FILE`), and the logging flags.
//!
//! A node's names: its topics are relative names resolved in the node's namespace (`__ns`,
//! default `/`), then remapped by the first rule whose expanded left side equals the expanded
//! name. `/clock` stays absolute, as in ROS. Parameters become the node's command-line flags
//! (`rate:=20` is `--rate 20`), so they are checked by the same rules and errors.

use std::path::{Path, PathBuf};

use crate::yaml::Node;

/// Why the ROS arguments cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RosArgsError {
    /// Flags inside `--ros-args` that rcl does not define (rclcpp's message).
    #[error("found unknown ROS arguments: {}", .0.iter().map(|a| format!("'{a}'")).collect::<Vec<_>>().join(", "))]
    Unknown(Vec<String>),
    /// A flag without its value.
    #[error("`{0}` at the end of --ros-args needs a value")]
    Missing(String),
    /// A remapping rule that is not `[node:]from:=to`.
    #[error("couldn't parse remap rule `{rule}`: {why}")]
    Remap {
        /// The rule.
        rule: String,
        /// What is wrong.
        why: String,
    },
    /// A parameter rule that is not `[node:]name:=value`.
    #[error("couldn't parse parameter rule `{rule}`: {why}")]
    Param {
        /// The rule.
        rule: String,
        /// What is wrong.
        why: String,
    },
    /// A parameters file that cannot be read or is not ROS's layout.
    #[error("{path}: {why}")]
    ParamsFile {
        /// The file (with `:line:column` when the YAML itself is bad).
        path: String,
        /// What is wrong.
        why: String,
    },
    /// Something these nodes do not do.
    #[error("{0}")]
    Unsupported(String),
}

/// A parameter's value, typed as rcl types a `-p` value.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// `true`, `false` (and YAML 1.1's `yes`/`on`/... on the command line).
    Bool(bool),
    /// An integer (decimal, `0x` hex or `0` octal on the command line).
    Int(i64),
    /// A floating-point number.
    Double(f64),
    /// Anything else, or a quoted value.
    String(String),
    /// `[a, b, ...]`, of one type.
    Array(Vec<ParamValue>),
}

/// One `-r` rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// The node it is for (`talker:` prefix), or every node.
    pub node: Option<String>,
    /// The name matched (`__node`, `__ns` or a topic name).
    pub from: String,
    /// Its replacement.
    pub to: String,
}

/// One `-p` rule or parameters-file entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// The node it is for, or every node.
    pub node: Option<String>,
    /// The parameter (`rate`, `use_sim_time`).
    pub name: String,
    /// Its value.
    pub value: ParamValue,
}

/// Everything given in `--ros-args` blocks, in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RosArgs {
    /// `-r` rules (and bare `from:=to` outside a block, which rcl still takes, with a warning).
    pub remaps: Vec<Remap>,
    /// `-p` rules.
    pub params: Vec<Param>,
    /// `--params-file` files.
    pub params_files: Vec<PathBuf>,
    /// `--log-level` (taken and not used: the nodes log JSON lines on stdout).
    pub log_level: Option<String>,
    /// Warnings to print (deprecated syntax).
    pub warnings: Vec<String>,
    /// The node's settings as they stand after parsing (every flag, given or default, by its
    /// parameter name), offered read-only through the ROS 2 parameter services.
    pub settings: Vec<Param>,
    /// `--disable-rosout-logs` (rcl's flag; `--enable-rosout-logs` undoes it): the node
    /// creates no `/rosout` writer.
    pub disable_rosout: bool,
    /// Not a ROS argument: set from the node's own `--no-parameter-services`, which leaves
    /// out the six `rcl_interfaces` services (twelve DDS endpoints), as rclcpp's
    /// `NodeOptions::start_parameter_services(false)` does.
    pub no_parameter_services: bool,
}

impl RosArgs {
    /// True when nothing was given.
    pub fn is_empty(&self) -> bool {
        self.remaps.is_empty()
            && self.params.is_empty()
            && self.params_files.is_empty()
            && self.log_level.is_none()
            && !self.disable_rosout
    }
}

/// Splits `args` into the program's own arguments and the ROS arguments: `--ros-args` opens a
/// block that `--` or the end closes; there may be several blocks.
pub fn split(
    args: impl IntoIterator<Item = String>,
) -> Result<(Vec<String>, RosArgs), RosArgsError> {
    let mut own = Vec::new();
    let mut ros = RosArgs::default();
    let mut unknown = Vec::new();
    let mut it = args.into_iter().peekable();
    let mut inside = false;
    while let Some(a) = it.next() {
        if !inside {
            if a == "--ros-args" {
                inside = true;
            } else if let Some(r) = (a.contains(":=") && !a.starts_with('-'))
                .then(|| parse_remap(&a).ok())
                .flatten()
            {
                // rcl still takes a bare rule outside a block; what does not parse as one is
                // the program's own argument.
                ros.remaps.push(r);
                ros.warnings.push(format!(
                    "found remap rule '{a}'. This syntax is deprecated. Use '--ros-args --remap {a}' instead."
                ));
            } else {
                own.push(a);
            }
            continue;
        }
        let mut value = |flag: &str| it.next().ok_or_else(|| RosArgsError::Missing(flag.into()));
        match a.as_str() {
            "--" => inside = false,
            "--ros-args" => {}
            "-r" | "--remap" => ros.remaps.push(parse_remap(&value(&a)?)?),
            "-p" | "--param" => ros.params.push(parse_param(&value(&a)?)?),
            "--params-file" => ros.params_files.push(PathBuf::from(value(&a)?)),
            "--log-level" => ros.log_level = Some(value(&a)?),
            "--log-config-file" | "--log-file-name" => {
                value(&a)?;
            }
            "-e" | "--enclave" => {
                return Err(RosArgsError::Unsupported(format!(
                    "{a}: DDS security (SROS 2 enclaves) is not supported by these nodes"
                )));
            }
            "--disable-rosout-logs" => ros.disable_rosout = true,
            "--enable-rosout-logs" => ros.disable_rosout = false,
            // The nodes log JSON lines on stdout whatever these say.
            f if ["stdout", "external-lib"].iter().any(|k| {
                f == format!("--enable-{k}-logs") || f == format!("--disable-{k}-logs")
            }) => {}
            _ => unknown.push(a),
        }
    }
    if !unknown.is_empty() {
        return Err(RosArgsError::Unknown(unknown));
    }
    Ok((own, ros))
}

/// `[node:]from:=to`.
fn parse_remap(rule: &str) -> Result<Remap, RosArgsError> {
    let bad = |why: &str| RosArgsError::Remap {
        rule: rule.into(),
        why: why.into(),
    };
    let (lhs, to) = rule.split_once(":=").ok_or_else(|| bad("no `:=`"))?;
    let (node, from) = node_prefix(lhs);
    // A topic rule may say so; the nodes have no services of their own to remap.
    let from = from.strip_prefix("rostopic://").unwrap_or(from);
    if from.starts_with("rosservice://") {
        return Err(bad(
            "rosservice:// rules: these nodes serve no services to remap",
        ));
    }
    if from.is_empty() || to.is_empty() {
        return Err(bad("both sides of `:=` must be names"));
    }
    if from.contains('*') || to.contains('\\') {
        return Err(bad(
            "wildcards and backreferences are not implemented (as in rcl)",
        ));
    }
    match from {
        "__node" | "__name" => {
            if !is_token(to) {
                return Err(bad("a node name is one token (letters, digits, `_`)"));
            }
        }
        "__ns" => {
            if !to.starts_with('/') || !(to == "/" || valid_name(to)) {
                return Err(bad("a namespace is fully qualified: /name[/name...]"));
            }
        }
        _ => {
            if !valid_name(from) || !valid_name(to) {
                return Err(bad("not a ROS name"));
            }
        }
    }
    let from = if from == "__name" { "__node" } else { from };
    Ok(Remap {
        node,
        from: from.into(),
        to: to.into(),
    })
}

/// `[node:]name:=value`.
fn parse_param(rule: &str) -> Result<Param, RosArgsError> {
    let bad = |why: &str| RosArgsError::Param {
        rule: rule.into(),
        why: why.into(),
    };
    let (lhs, value) = rule.split_once(":=").ok_or_else(|| bad("no `:=`"))?;
    let (node, name) = node_prefix(lhs);
    if name.is_empty() || !name.split(['.', '/']).all(is_token) {
        return Err(bad("a parameter name is tokens joined by `.`"));
    }
    if value.is_empty() {
        return Err(bad("no value after `:=`"));
    }
    Ok(Param {
        node,
        name: name.into(),
        value: parse_value(value).map_err(|w| bad(&w))?,
    })
}

/// Splits `talker:rest` into the node prefix and the rest (`/a:b` is not a prefix).
fn node_prefix(lhs: &str) -> (Option<String>, &str) {
    match lhs.split_once(':') {
        Some((n, rest)) if is_token(n) && !rest.starts_with("//") => (Some(n.into()), rest),
        _ => (None, lhs),
    }
}

fn is_token(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with(|c: char| c.is_ascii_digit())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A ROS topic or namespace name: tokens joined by `/`, relative, absolute (`/a/b`) or private
/// (`~/a`); `/` alone is a namespace, not a topic.
fn valid_name(s: &str) -> bool {
    let body = s
        .strip_prefix("~/")
        .or_else(|| s.strip_prefix('/'))
        .unwrap_or(s);
    s == "~" || (!body.is_empty() && body.split('/').all(is_token))
}

/// A `-p` value, typed as rcl types it (`rcl_yaml_param_parser`: quoted → string; YAML 1.1
/// booleans; `strtoll` base 0; `strtod`; else string; `[...]` → an array of one type).
pub fn parse_value(v: &str) -> Result<ParamValue, String> {
    let v = v.trim();
    if let Some(inner) = v.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
        let items: Vec<ParamValue> = if inner.trim().is_empty() {
            Vec::new()
        } else {
            inner
                .split(',')
                .map(parse_value)
                .collect::<Result<_, _>>()?
        };
        if items.iter().any(|i| matches!(i, ParamValue::Array(_))) {
            return Err("arrays of arrays are not parameters".into());
        }
        if items
            .windows(2)
            .any(|w| std::mem::discriminant(&w[0]) != std::mem::discriminant(&w[1]))
        {
            return Err("sequence should be of same type".into());
        }
        return Ok(ParamValue::Array(items));
    }
    for q in ['"', '\''] {
        if let Some(s) = v.strip_prefix(q).and_then(|s| s.strip_suffix(q)) {
            return Ok(ParamValue::String(s.into()));
        }
    }
    const TRUE: [&str; 8] = ["y", "Y", "yes", "Yes", "YES", "true", "True", "TRUE"];
    const FALSE: [&str; 8] = ["n", "N", "no", "No", "NO", "false", "False", "FALSE"];
    if TRUE.contains(&v) || ["on", "On", "ON"].contains(&v) {
        return Ok(ParamValue::Bool(true));
    }
    if FALSE.contains(&v) || ["off", "Off", "OFF"].contains(&v) {
        return Ok(ParamValue::Bool(false));
    }
    if let Some(i) = parse_int(v) {
        return Ok(ParamValue::Int(i));
    }
    match v {
        ".inf" | ".Inf" | ".INF" | "+.inf" => return Ok(ParamValue::Double(f64::INFINITY)),
        "-.inf" | "-.Inf" | "-.INF" => return Ok(ParamValue::Double(f64::NEG_INFINITY)),
        ".nan" | ".NaN" | ".NAN" => return Ok(ParamValue::Double(f64::NAN)),
        _ => {}
    }
    if let Ok(d) = v.parse::<f64>()
        && !v
            .chars()
            .any(|c| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
    {
        return Ok(ParamValue::Double(d));
    }
    Ok(ParamValue::String(v.into()))
}

/// `strtoll(v, 0)` over the whole text: decimal, `0x` hex, `0` octal.
fn parse_int(v: &str) -> Option<i64> {
    let (neg, digits) = match v.strip_prefix('-') {
        Some(d) => (true, d),
        None => (false, v.strip_prefix('+').unwrap_or(v)),
    };
    let all = |d: &str, ok: fn(&char) -> bool| !d.is_empty() && d.chars().all(|c| ok(&c));
    let mag = if let Some(h) = digits
        .strip_prefix("0x")
        .or_else(|| digits.strip_prefix("0X"))
    {
        if !all(h, char::is_ascii_hexdigit) {
            return None;
        }
        i64::from_str_radix(h, 16).ok()?
    } else if digits.len() > 1 && digits.starts_with('0') {
        if !all(&digits[1..], |c| ('0'..='7').contains(c)) {
            return None;
        }
        i64::from_str_radix(&digits[1..], 8).ok()?
    } else if !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) {
        digits.parse().ok()?
    } else {
        return None;
    };
    Some(if neg { -mag } else { mag })
}

/// A node's name, namespace and remapping rules: how it names its topics.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeNames {
    /// The node's name (`swarm_control`, or `__node`'s).
    pub name: String,
    /// Its namespace (`/`, or `__ns`'s).
    pub namespace: String,
    remaps: Vec<Remap>,
}

impl NodeNames {
    /// A node called `name` in `/` with no rules.
    pub fn plain(name: &str) -> NodeNames {
        NodeNames {
            name: name.into(),
            namespace: "/".into(),
            remaps: Vec::new(),
        }
    }

    /// The node first called `default_name`, renamed and moved by `args`' rules (rcl's order:
    /// `__node` first, then `__ns` matched against the new name).
    pub fn new(default_name: &str, args: &RosArgs) -> NodeNames {
        let mine = |r: &&Remap, name: &str| r.node.as_deref().is_none_or(|n| n == name);
        let name = args
            .remaps
            .iter()
            .find(|r| r.from == "__node" && mine(r, default_name))
            .map_or(default_name.to_string(), |r| r.to.clone());
        let namespace = args
            .remaps
            .iter()
            .find(|r| r.from == "__ns" && mine(r, &name))
            .map_or("/".to_string(), |r| r.to.trim_end_matches('/').to_string());
        let namespace = if namespace.is_empty() {
            "/".into()
        } else {
            namespace
        };
        let remaps = args
            .remaps
            .iter()
            .filter(|r| r.from != "__node" && r.from != "__ns" && mine(r, &name))
            .cloned()
            .collect();
        NodeNames {
            name,
            namespace,
            remaps,
        }
    }

    /// `name` fully qualified in this node: `/x` stays, `~x` is `<ns>/<node>/x`, `x` is
    /// `<ns>/x`.
    pub fn expand(&self, name: &str) -> String {
        let ns = self.namespace.trim_end_matches('/');
        if name.starts_with('/') {
            name.into()
        } else if let Some(p) = name.strip_prefix('~') {
            let p = p.trim_start_matches('/');
            if p.is_empty() {
                format!("{ns}/{}", self.name)
            } else {
                format!("{ns}/{}/{p}", self.name)
            }
        } else {
            format!("{ns}/{name}")
        }
    }

    /// The topic a node's `name` becomes: expanded, then the first rule whose expanded left
    /// side is the same name gives its expanded right side.
    pub fn resolve(&self, name: &str) -> String {
        let full = self.expand(name);
        self.remaps
            .iter()
            .find(|r| self.expand(&r.from) == full)
            .map_or(full, |r| self.expand(&r.to))
    }

    /// The fully qualified node name (`/team_a/swarm_control`).
    pub fn fully_qualified(&self) -> String {
        self.expand("~")
    }

    /// The parameters for this node, in the order they apply (files first, each in turn,
    /// then `-p` rules; a later one overrides an earlier one of the same name).
    pub fn parameters(&self, args: &RosArgs) -> Result<Vec<Param>, RosArgsError> {
        let mut out = Vec::new();
        for f in &args.params_files {
            out.extend(
                read_params_file(f)?
                    .into_iter()
                    .filter(|(key, _)| node_key_matches(key, &self.fully_qualified()))
                    .map(|(_, p)| p),
            );
        }
        out.extend(
            args.params
                .iter()
                .filter(|p| p.node.as_deref().is_none_or(|n| n == self.name))
                .cloned(),
        );
        Ok(out)
    }
}

/// Does a parameters-file key (`/**`, `swarm_control`, `/team_a/*`) select the node `fqn`?
/// rclcpp turns `/*` into one name and `/**` into any number (`resolve_parameter_overrides`).
/// Matched by dynamic programming over the two lists of names (no backtracking).
fn node_key_matches(key: &str, fqn: &str) -> bool {
    let key = key.strip_prefix('/').unwrap_or(key);
    let mut k: Vec<&str> = Vec::new();
    for seg in key.split('/') {
        if !(seg == "**" && k.last() == Some(&"**")) {
            k.push(seg);
        }
    }
    let n: Vec<&str> = fqn.split('/').filter(|s| !s.is_empty()).collect();
    // ok[j]: the keys so far match the first j names.
    let mut ok = vec![false; n.len() + 1];
    ok[0] = true;
    for seg in k {
        let mut next = vec![false; n.len() + 1];
        for j in 0..=n.len() {
            next[j] = match seg {
                "**" => ok[j] || (j > 0 && next[j - 1]),
                "*" => j > 0 && ok[j - 1],
                s => j > 0 && ok[j - 1] && n[j - 1] == s,
            };
        }
        ok = next;
    }
    ok[n.len()]
}

/// A parameters file: `node_key: {ros__parameters: {name: value, group: {name: value}}}`,
/// nested keys above `ros__parameters` joined by `/`, nested parameters by `.`; plain values
/// typed as `-p` values are (rcl's rules), quoted ones strings.
pub fn read_params_file(path: &Path) -> Result<Vec<(String, Param)>, RosArgsError> {
    let bad = |why: String| RosArgsError::ParamsFile {
        path: path.display().to_string(),
        why,
    };
    let text = read_bounded(path, MAX_PARAMS_FILE_BYTES).map_err(&bad)?;
    let docs = crate::yaml::parse(&text).map_err(|e| RosArgsError::ParamsFile {
        path: format!("{}:{}:{}", path.display(), e.line, e.col),
        why: e.why,
    })?;
    let mut out = Vec::new();
    for doc in &docs {
        let Node::Map(top) = doc else {
            return Err(bad("the top level is a map of node names".into()));
        };
        for (k, v, _) in top {
            node_entries(k, v, &mut out).map_err(&bad)?;
        }
    }
    Ok(out)
}

/// The largest parameters file read (a launch file's are a few hundred bytes).
pub const MAX_PARAMS_FILE_BYTES: u64 = aeroswarm_types::limits::MAX_ROS_FILE_BYTES;

/// The text of a regular file of at most `max` bytes (a device or a FIFO is refused, not
/// read without end).
pub fn read_bounded(path: &Path, max: u64) -> Result<String, String> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err("not a regular file".into());
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(max + 1).read_to_end(&mut bytes))
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > max {
        return Err(format!("larger than {max} bytes"));
    }
    String::from_utf8(bytes).map_err(|_| "not UTF-8 text".into())
}

fn node_entries(key: &str, v: &Node, out: &mut Vec<(String, Param)>) -> Result<(), String> {
    let Node::Map(h) = v else {
        return Err(format!("`{key}`: expected a map holding `ros__parameters`"));
    };
    for (k, v, _) in h {
        if k == "ros__parameters" {
            param_entries(key, "", v, out)?;
        } else {
            node_entries(&format!("{key}/{k}"), v, out)?;
        }
    }
    Ok(())
}

fn param_entries(
    node: &str,
    prefix: &str,
    v: &Node,
    out: &mut Vec<(String, Param)>,
) -> Result<(), String> {
    let Node::Map(h) = v else {
        return Err(format!("`{node}`: ros__parameters must be a map"));
    };
    for (k, v, (line, col)) in h {
        let name = format!("{prefix}{k}");
        if let Node::Map(_) = v {
            param_entries(node, &format!("{name}."), v, out)?;
            continue;
        }
        let value =
            node_value(v).map_err(|e| format!("{line}:{col}: `{node}` parameter `{name}`: {e}"))?;
        out.push((
            node.into(),
            Param {
                node: None,
                name,
                value,
            },
        ));
    }
    Ok(())
}

fn node_value(v: &Node) -> Result<ParamValue, String> {
    let scalar = |s: &str, plain: bool| {
        if plain {
            parse_value(s)
        } else {
            Ok(ParamValue::String(s.into()))
        }
    };
    match v {
        Node::Scalar(s, plain) if *plain && s.starts_with('[') => {
            Err("a plain value cannot start with `[`".into())
        }
        Node::Scalar(s, plain) => scalar(s, *plain),
        Node::Seq(items) => {
            let items: Vec<ParamValue> = items
                .iter()
                .map(|i| match i {
                    Node::Scalar(s, plain) => scalar(s, *plain),
                    _ => Err("a list of lists or maps is not a parameter".into()),
                })
                .collect::<Result<_, _>>()?;
            if items
                .windows(2)
                .any(|w| std::mem::discriminant(&w[0]) != std::mem::discriminant(&w[1]))
            {
                return Err("sequence should be of same type".into());
            }
            Ok(ParamValue::Array(items))
        }
        Node::Map(_) => Err("a map is not a parameter value".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn blocks_open_at_ros_args_and_close_at_double_dash() {
        let (own, ros) = split(args(
            "aeroswarm ros2 control --drones 3 --ros-args -r __ns:=/a -p rate:=20 -- --fence 50 \
             --ros-args --remap talker:x:=y",
        ))
        .unwrap();
        assert_eq!(own, args("aeroswarm ros2 control --drones 3 --fence 50"));
        assert_eq!(ros.remaps.len(), 2);
        assert_eq!(ros.remaps[1].node.as_deref(), Some("talker"));
        assert_eq!(ros.params[0].value, ParamValue::Int(20));
    }

    #[test]
    fn bad_ros_arguments_are_refused_with_the_reason() {
        for (line, want) in [
            ("--ros-args --foo", "found unknown ROS arguments: '--foo'"),
            ("--ros-args x:=y", "found unknown ROS arguments: 'x:=y'"),
            ("--ros-args -r", "needs a value"),
            ("--ros-args -r foo", "no `:=`"),
            ("--ros-args -r foo:=", "both sides"),
            ("--ros-args -r __ns:=relative", "fully qualified"),
            ("--ros-args -r __node:=/a/b", "one token"),
            ("--ros-args -r foo/*:=bar", "wildcards"),
            ("--ros-args -p rate:=", "no value"),
            ("--ros-args -p 9x:=1", "tokens"),
            ("--ros-args -p a:=[1,x]", "same type"),
            ("--ros-args -e /enclave", "not supported"),
            ("--ros-args -r foo:=/", "not a ROS name"),
            ("--ros-args -r foo:=~x", "not a ROS name"),
            ("--ros-args -r rosservice://a:=b", "no services"),
        ] {
            let e = split(args(line)).unwrap_err().to_string();
            assert!(e.contains(want), "{line}: {e}");
        }
        let (_, ros) = split(args("--ros-args --log-level debug --disable-rosout-logs")).unwrap();
        assert_eq!(ros.log_level.as_deref(), Some("debug"));
        assert!(ros.disable_rosout);
        let (_, ros) = split(args("--ros-args --disable-rosout-logs")).unwrap();
        assert!(
            !ros.is_empty(),
            "a node that takes no ROS arguments refuses this one too"
        );
        let (_, ros) = split(args(
            "--ros-args --disable-rosout-logs --enable-rosout-logs",
        ))
        .unwrap();
        assert!(!ros.disable_rosout, "the last of the two wins, as in rcl");
    }

    #[test]
    fn values_are_typed_as_rcl_types_them() {
        use ParamValue::*;
        for (v, want) in [
            ("true", Bool(true)),
            ("Off", Bool(false)),
            ("yes", Bool(true)),
            ("20", Int(20)),
            ("-7", Int(-7)),
            ("0x10", Int(16)),
            ("010", Int(8)),
            ("2.5", Double(2.5)),
            ("1e3", Double(1000.0)),
            ("'20'", String("20".into())),
            ("circle", String("circle".into())),
            ("[1, 2]", Array(vec![Int(1), Int(2)])),
            ("[a,b]", Array(vec![String("a".into()), String("b".into())])),
            ("0x-5", String("0x-5".into())),
            ("0-7", String("0-7".into())),
            ("09", Double(9.0)),
        ] {
            assert_eq!(parse_value(v).unwrap(), want, "{v}");
        }
    }

    #[test]
    fn names_resolve_in_the_namespace_then_remap_by_the_first_matching_rule() {
        let (_, ros) = split(args(
            "--ros-args -r __node:=ctl -r __ns:=/team_a -r formation_command:=/cmd \
             -r /team_a/formation_command:=/other -r other_node:drone_0/pose:=/x",
        ))
        .unwrap();
        let n = NodeNames::new("swarm_control", &ros);
        assert_eq!(n.name, "ctl");
        assert_eq!(n.fully_qualified(), "/team_a/ctl");
        assert_eq!(n.resolve("drone_0/pose"), "/team_a/drone_0/pose");
        assert_eq!(n.resolve("formation_command"), "/cmd");
        assert_eq!(n.resolve("/clock"), "/clock");
        assert_eq!(n.resolve("~/status"), "/team_a/ctl/status");
        let plain = NodeNames::new("swarm_control", &RosArgs::default());
        assert_eq!(plain.resolve("drone_0/pose"), "/drone_0/pose");
        // __ns after __node is matched against the new name (rcl's order).
        let (_, ros) = split(args("--ros-args -r swarm_control:__ns:=/x -r __node:=foo")).unwrap();
        assert_eq!(NodeNames::new("swarm_control", &ros).namespace, "/");
    }

    #[test]
    fn parameters_files_select_nodes_by_key_and_nest_names() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("p.yaml");
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    rate: 5.0\n    use_sim_time: true\n\
             /team_a/ctl:\n  ros__parameters:\n    rate: 20.0\n    fence: {half: 3}\n\
             other:\n  ros__parameters:\n    rate: 1.0\n",
        )
        .unwrap();
        let (_, ros) = split(vec![
            "--ros-args".into(),
            "--params-file".into(),
            f.display().to_string(),
            "-p".into(),
            "drones:=7".into(),
            "-p".into(),
            "other:drones:=1".into(),
        ])
        .unwrap();
        let n = NodeNames::new(
            "ctl",
            &RosArgs {
                remaps: vec![parse_remap("__ns:=/team_a").unwrap()],
                ..RosArgs::default()
            },
        );
        let p: Vec<(String, ParamValue)> = n
            .parameters(&ros)
            .unwrap()
            .into_iter()
            .map(|p| (p.name, p.value))
            .collect();
        assert_eq!(
            p,
            vec![
                ("rate".into(), ParamValue::Double(5.0)),
                ("use_sim_time".into(), ParamValue::Bool(true)),
                ("rate".into(), ParamValue::Double(20.0)),
                ("fence.half".into(), ParamValue::Int(3)),
                ("drones".into(), ParamValue::Int(7)),
            ]
        );
        assert!(node_key_matches("/*/ctl", "/team_a/ctl"));
        assert!(!node_key_matches("/*", "/team_a/ctl"));
        assert!(node_key_matches("ctl", "/ctl"));
        assert!(node_key_matches("/**/ctl", "/ctl") && node_key_matches("/**/ctl", "/a/b/ctl"));
        // No backtracking: a key of many `**` against a deep name is linear work.
        let deep = format!("/{}", vec!["a"; 300].join("/"));
        let key = format!("{}/zz", "/**".repeat(300));
        assert!(!node_key_matches(&key, &deep));
        let key: String = (0..300).map(|_| "/*/**").collect();
        assert!(node_key_matches(&key, &deep));
        // Plain values are typed by rcl's rules (YAML 1.1 booleans, octal), quoted ones are text.
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    a: yes\n    b: 010\n    c: '010'\n    d: .inf\n",
        )
        .unwrap();
        let v: Vec<ParamValue> = read_params_file(&f)
            .unwrap()
            .into_iter()
            .map(|(_, p)| p.value)
            .collect();
        assert_eq!(
            v[..3],
            [
                ParamValue::Bool(true),
                ParamValue::Int(8),
                ParamValue::String("010".into())
            ]
        );
        assert_eq!(v[3], ParamValue::Double(f64::INFINITY));
        for (path, want) in [
            (Path::new("/dev/zero"), "not a regular file"),
            (dir.path(), "not a regular file"),
        ] {
            let e = read_params_file(path).unwrap_err().to_string();
            assert!(e.contains(want), "{e}");
        }
        std::fs::write(&f, "a: [1,\n").unwrap();
        let e = read_params_file(&f).unwrap_err().to_string();
        assert!(e.contains("p.yaml:"), "{e}");
    }
}
