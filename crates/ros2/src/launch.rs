//! `aeroswarm launch FILE`: a swarm described in a TOML launch file — which nodes, how many,
//! on which DDS domain — started as processes of this executable, supervised (a node that
//! fails is restarted when asked, a required node that ends ends the launch) and shut down
//! cleanly: SIGINT to every node, then SIGKILL after a grace period.
//!
//! ```toml
//! domain = 1                       # default ROS_DOMAIN_ID
//! [[node]]
//! name = "agent_{i}"               # `{i}` is 0..count-1
//! count = 4
//! args = ["ros2", "agent", "--id", "{i}", "--plan", "out/plan"]
//! restart = "on-failure"           # or "never" (default)
//! required = false                 # default true: its end ends the launch
//! ```

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use aeroswarm_show::diag::Diagnostic;

use crate::bus::{Stop, stopped};

/// When to restart a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// Never.
    #[default]
    Never,
    /// When it exits with an error (at most 3 times).
    OnFailure,
}

/// One `[[node]]` entry.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeEntry {
    /// Name (`{i}` expands).
    pub name: String,
    /// Arguments of `aeroswarm` (`{i}` expands).
    pub args: Vec<String>,
    /// Copies.
    #[serde(default = "one")]
    pub count: usize,
    /// Domain (default: the file's).
    pub domain: Option<u16>,
    /// Restart policy.
    #[serde(default)]
    pub restart: Restart,
    /// Whether its end ends the launch.
    #[serde(default = "yes")]
    pub required: bool,
    /// Seconds to wait after starting the previous entries.
    #[serde(default)]
    pub delay_s: f64,
}

fn one() -> usize {
    1
}
fn yes() -> bool {
    true
}

/// A launch file.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchFile {
    /// Default domain.
    #[serde(default)]
    pub domain: u16,
    /// Nodes.
    #[serde(rename = "node")]
    pub nodes: Vec<NodeEntry>,
}

/// One process to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    /// Its name.
    pub name: String,
    /// Arguments.
    pub args: Vec<String>,
    /// Domain.
    pub domain: u16,
    /// Restart policy.
    pub restart: Restart,
    /// Required.
    pub required: bool,
    /// Delay before starting (s).
    pub delay_s: f64,
}

/// Reads and expands a launch file; errors say `file:line:column`.
pub fn load(path: &Path) -> Result<Vec<Planned>, Box<Diagnostic>> {
    let text = aeroswarm_show::io::read_text(path)
        .map_err(|e| Box::new(Diagnostic::error(path, format!("cannot read: {e}"))))?;
    parse(path, &text)
}

/// Parses launch-file `text` (named `path` in errors).
pub fn parse(path: &Path, text: &str) -> Result<Vec<Planned>, Box<Diagnostic>> {
    let file: LaunchFile = toml::from_str(text).map_err(|e| {
        let d = Diagnostic::error(path, e.message().to_string());
        Box::new(match e.span() {
            Some(s) => d.at_offset(text, s.start),
            None => d,
        })
    })?;
    let at = |k: usize, key: &str, msg: String| {
        let spans = aeroswarm_show::source::TomlSpans::new(text);
        let d = Diagnostic::error(path, msg);
        Box::new(match spans.offset(&format!("node[{k}].{key}")) {
            Some(o) => d.at_offset(text, o),
            None => d,
        })
    };
    if file.domain > 232 {
        return Err(Box::new(Diagnostic::error(path, "`domain` must be 0–232")));
    }
    let mut out = Vec::new();
    let mut names = std::collections::BTreeSet::new();
    for (k, n) in file.nodes.iter().enumerate() {
        if n.args.is_empty() {
            return Err(at(
                k,
                "args",
                "`args` is empty: give the aeroswarm subcommand".into(),
            ));
        }
        if n.count == 0 || n.count > 10_000 {
            return Err(at(k, "count", "`count` must be 1–10000".into()));
        }
        if n.domain.is_some_and(|d| d > 232) {
            return Err(at(k, "domain", "`domain` must be 0–232".into()));
        }
        if !(n.delay_s.is_finite() && n.delay_s >= 0.0) {
            return Err(at(
                k,
                "delay_s",
                "`delay_s` must be a non-negative number".into(),
            ));
        }
        if n.count > 1 && !n.name.contains("{i}") {
            return Err(at(
                k,
                "name",
                format!(
                    "`{}` is started {} times: put `{{i}}` in the name",
                    n.name, n.count
                ),
            ));
        }
        for i in 0..n.count {
            let ex = |s: &str| s.replace("{i}", &i.to_string());
            let name = ex(&n.name);
            if !names.insert(name.clone()) {
                return Err(at(k, "name", format!("two nodes are named `{name}`")));
            }
            out.push(Planned {
                name,
                args: n.args.iter().map(|a| ex(a)).collect(),
                domain: n.domain.unwrap_or(file.domain),
                restart: n.restart,
                required: n.required,
                delay_s: if i == 0 { n.delay_s } else { 0.0 },
            });
        }
    }
    if out.is_empty() {
        return Err(Box::new(Diagnostic::error(path, "no `[[node]]` to launch")));
    }
    Ok(out)
}

/// How the launch ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LaunchOutcome {
    /// Exit code of every node as last seen (`None`: killed by a signal).
    pub exits: Vec<(String, Option<i32>)>,
    /// Why the launch stopped.
    pub reason: String,
    /// Restarts done.
    pub restarts: usize,
    /// The required node whose failure ended the launch, and its exit code (`None`: a signal).
    pub failed_required: Option<(String, Option<i32>)>,
}

struct Running {
    plan: Planned,
    child: Option<Child>,
    exit: Option<Option<i32>>,
    restarts: usize,
}

fn spawn(exe: &Path, p: &Planned, lines: &mpsc::Sender<String>) -> std::io::Result<Child> {
    let mut c = Command::new(exe)
        .args(&p.args)
        .env("ROS_DOMAIN_ID", p.domain.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    for pipe in [
        c.stdout
            .take()
            .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        c.stderr
            .take()
            .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
    ]
    .into_iter()
    .flatten()
    {
        let tx = lines.clone();
        let name = p.name.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                if tx.send(format!("[{name}] {line}")).is_err() {
                    break;
                }
            }
        });
    }
    Ok(c)
}

fn interrupt(c: &Child) {
    use nix::sys::signal::{Signal, kill};
    use nix::unistd::Pid;
    let _ = kill(Pid::from_raw(c.id() as i32), Signal::SIGINT);
}

/// Runs the nodes of `plan` as processes of `exe` until a required node ends, every node has
/// ended, or `stop` is set; then stops the rest (SIGINT, SIGKILL after `grace`).
pub fn supervise(
    exe: &Path,
    plan: &[Planned],
    stop: &Option<Stop>,
    grace: Duration,
    log: &mut dyn FnMut(&str),
) -> std::io::Result<LaunchOutcome> {
    let (tx, rx) = mpsc::channel::<String>();
    let mut nodes: Vec<Running> = Vec::new();
    let t0 = Instant::now();
    let mut delay = 0.0;
    let reason;
    let mut failed_required = None;
    let mut restarts = 0;
    for p in plan {
        delay += p.delay_s;
        while t0.elapsed().as_secs_f64() < delay && !stopped(stop) {
            while let Ok(l) = rx.try_recv() {
                log(&l);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let child = spawn(exe, p, &tx)?;
        log(&format!(
            "launch: started {} (pid {}, domain {})",
            p.name,
            child.id(),
            p.domain
        ));
        nodes.push(Running {
            plan: p.clone(),
            child: Some(child),
            exit: None,
            restarts: 0,
        });
    }
    'watch: loop {
        while let Ok(l) = rx.try_recv() {
            log(&l);
        }
        if stopped(stop) {
            reason = "interrupted".into();
            break;
        }
        for n in nodes.iter_mut() {
            let Some(c) = n.child.as_mut() else { continue };
            let Some(status) = c.try_wait()? else {
                continue;
            };
            let code = status.code();
            n.child = None;
            n.exit = Some(code);
            log(&format!(
                "launch: {} exited ({})",
                n.plan.name,
                match code {
                    Some(c) => format!("code {c}"),
                    None => "signal".into(),
                }
            ));
            if n.plan.restart == Restart::OnFailure && code != Some(0) && n.restarts < 3 {
                n.restarts += 1;
                restarts += 1;
                n.child = Some(spawn(exe, &n.plan, &tx)?);
                n.exit = None;
                log(&format!(
                    "launch: restarted {} ({} of 3)",
                    n.plan.name, n.restarts
                ));
                continue;
            }
            if n.plan.required {
                reason = format!("{} ended", n.plan.name);
                if code != Some(0) {
                    failed_required = Some((n.plan.name.clone(), code));
                }
                break 'watch;
            }
        }
        if nodes.iter().all(|n| n.child.is_none()) {
            reason = "every node ended".into();
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    // Shut down: SIGINT first, then SIGKILL after the grace period.
    for n in &nodes {
        if let Some(c) = &n.child {
            interrupt(c);
        }
    }
    let until = Instant::now() + grace;
    loop {
        while let Ok(l) = rx.try_recv() {
            log(&l);
        }
        let mut alive = false;
        for n in nodes.iter_mut() {
            if let Some(c) = n.child.as_mut() {
                match c.try_wait()? {
                    Some(s) => {
                        n.exit = Some(s.code());
                        n.child = None;
                    }
                    None => alive = true,
                }
            }
        }
        if !alive {
            break;
        }
        if Instant::now() > until {
            for n in nodes.iter_mut() {
                if let Some(mut c) = n.child.take() {
                    log(&format!(
                        "launch: {} did not stop in time; killed",
                        n.plan.name
                    ));
                    let _ = c.kill();
                    n.exit = c.wait().ok().map(|s| s.code());
                }
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(tx);
    std::thread::sleep(Duration::from_millis(50));
    while let Ok(l) = rx.try_recv() {
        log(&l);
    }
    Ok(LaunchOutcome {
        exits: nodes
            .iter()
            .map(|n| (n.plan.name.clone(), n.exit.flatten()))
            .collect(),
        reason,
        restarts,
        failed_required,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_expand_and_domains_default() {
        let p = parse(
            Path::new("l.toml"),
            "domain = 3\n[[node]]\nname = \"sim\"\nargs = [\"ros2\", \"sim\"]\n[[node]]\nname = \"agent_{i}\"\ncount = 2\nargs = [\"ros2\", \"agent\", \"--id\", \"{i}\"]\ndomain = 4\nrestart = \"on-failure\"\nrequired = false\n",
        )
        .unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(p[0].domain, 3);
        assert_eq!(p[2].name, "agent_1");
        assert_eq!(p[2].args, ["ros2", "agent", "--id", "1"]);
        assert_eq!(p[2].domain, 4);
        assert_eq!(p[2].restart, Restart::OnFailure);
        assert!(!p[2].required);
    }

    #[test]
    fn a_failed_required_node_ends_the_launch_and_the_others_are_stopped() {
        let node = |name: &str, script: &str, required: bool| Planned {
            name: name.into(),
            args: vec!["-c".into(), script.into()],
            domain: 0,
            restart: Restart::Never,
            required,
            delay_s: 0.0,
        };
        let plan = [
            node("waits", "sleep 30", false),
            node("fails", "exit 3", true),
        ];
        let started = std::time::Instant::now();
        let mut lines = Vec::new();
        let out = supervise(
            Path::new("/bin/sh"),
            &plan,
            &None,
            Duration::from_secs(5),
            &mut |l| lines.push(l.to_string()),
        )
        .unwrap();
        assert_eq!(out.failed_required, Some(("fails".into(), Some(3))));
        assert_eq!(out.reason, "fails ended");
        // The waiting node was interrupted, not left to run its 30 s.
        assert!(started.elapsed() < Duration::from_secs(10), "{lines:?}");
        assert_eq!(out.exits[0].0, "waits");
        assert_ne!(out.exits[0].1, Some(0));
    }

    #[test]
    fn bad_launch_files_say_where() {
        let cases = [
            (
                "[[node]]\nname = \"a\"\nargs = []\n",
                "3:8",
                "`args` is empty",
            ),
            (
                "[[node]]\nname = \"a\"\nargs = [\"x\"]\ncount = 2\n",
                "",
                "put `{i}`",
            ),
            (
                "[[node]]\nname = \"a\"\nargs = [\"x\"]\nrestrat = \"never\"\n",
                "4:1",
                "unknown field",
            ),
            (
                "[[node]]\nname = \"a\"\nargs = [\"x\"]\nrestart = \"always\"\n",
                "4:11",
                "unknown variant",
            ),
            (
                "[[node]]\nname = \"a\"\nargs = [\"x\"]\n[[node]]\nname = \"a\"\nargs = [\"y\"]\n",
                "",
                "two nodes are named `a`",
            ),
            (
                "domain = 999\n[[node]]\nname = \"a\"\nargs = [\"x\"]\n",
                "",
                "0–232",
            ),
        ];
        for (text, pos, want) in cases {
            let e = parse(Path::new("l.toml"), text).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
            assert!(e.contains(&format!("l.toml:{pos}")), "{text}: {e}");
        }
    }
}
