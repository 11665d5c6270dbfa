//! Docs that run: every fenced `toml` and `json` example in the README and `docs/` is taken
//! out and checked by the parser it documents — show files are loaded and validated, faults
//! and launch files parsed and checked, trajectory files parsed, checked and certified. An
//! example that would not work for a reader fails here, with its file and line.

use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every fenced block of `lang` in `text`: (line of the fence, body).
fn blocks(text: &str, lang: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut open: Option<(usize, String)> = None;
    for (i, line) in text.lines().enumerate() {
        let fence = line.trim_start();
        match &mut open {
            None if fence == format!("```{lang}") => open = Some((i + 1, String::new())),
            Some(_) if fence.starts_with("```") => out.push(open.take().unwrap()),
            Some((_, body)) => {
                body.push_str(line);
                body.push('\n');
            }
            None => {}
        }
    }
    out
}

fn documents() -> Vec<(PathBuf, String)> {
    let mut files = vec![repo().join("README.md")];
    for e in std::fs::read_dir(repo().join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            files.push(p);
        }
    }
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let t = std::fs::read_to_string(&p).unwrap();
            (p, t)
        })
        .collect()
}

/// Checks one example; `Err` says why it does not work.
fn check(lang: &str, body: &str, at: &Path) -> Result<&'static str, String> {
    let assets = aeroswarm_show::FileAssets::new(repo().join("examples"));
    if lang == "toml" && body.contains("[[formations]]") {
        return aeroswarm_show::load_str(body, &at.with_extension("toml"), &assets)
            .map(|_| "show")
            .map_err(|e| e.to_string());
    }
    if lang == "json" && body.contains("\"formations\"") {
        return aeroswarm_show::load_str(body, &at.with_extension("json"), &assets)
            .map(|_| "show")
            .map_err(|e| e.to_string());
    }
    if lang == "toml" && body.contains("[[node]]") {
        return aeroswarm_ros2::launch::parse(at, body)
            .map(|_| "launch")
            .map_err(|e| e.to_string());
    }
    if lang == "toml" && (body.contains("[[failures]]") || body.contains("gps_sigma_m")) {
        let f: aeroswarm_sim::Faults = toml::from_str(body).map_err(|e| e.to_string())?;
        return f.check(20).map(|_| "faults");
    }
    if lang == "json" && body.contains("aeroswarm-trajectories") {
        let f: aeroswarm_plan::file::TrajectoriesFile =
            serde_json::from_str(body).map_err(|e| e.to_string())?;
        let (plan, limits) = f.to_plan().map_err(|e| e.to_string())?;
        let c = aeroswarm_plan::certify(&plan, &limits);
        return if c.certified {
            Ok("trajectories")
        } else {
            Err(format!("not certified: {:?}", c.violations))
        };
    }
    // Anything else must at least parse as what its fence says.
    match lang {
        "toml" => toml::from_str::<toml::Table>(body)
            .map(|_| "toml")
            .map_err(|e| e.to_string()),
        _ => serde_json::from_str::<serde_json::Value>(body)
            .map(|_| "json")
            .map_err(|e| e.to_string()),
    }
}

#[test]
fn every_toml_and_json_example_in_the_docs_works() {
    let mut checked = Vec::new();
    let mut broken = Vec::new();
    for (path, text) in documents() {
        for lang in ["toml", "json"] {
            for (line, body) in blocks(&text, lang) {
                let name = format!(
                    "{}:{line}",
                    path.strip_prefix(repo()).unwrap_or(&path).display()
                );
                match check(lang, &body, &path) {
                    Ok(kind) => checked.push(format!("{name} ({kind})")),
                    Err(e) => broken.push(format!("{name}: {e}")),
                }
            }
        }
    }
    assert!(
        broken.is_empty(),
        "examples that do not work:\n{}",
        broken.join("\n\n")
    );
    // The examples this test is known to cover (so a renamed fence cannot skip them).
    for want in [
        "docs/show-format.md",
        "docs/simulation.md",
        "docs/ros2.md",
        "docs/trajectory-format.md",
    ] {
        assert!(
            checked.iter().any(|c| c.starts_with(want)),
            "no example checked in {want}: {checked:?}"
        );
    }
    assert!(
        checked.iter().filter(|c| c.contains("(show)")).count() >= 2,
        "{checked:?}"
    );
}

#[test]
fn the_readme_cites_only_files_that_exist() {
    let text = std::fs::read_to_string(repo().join("README.md")).unwrap();
    for word in text.split(|c: char| c.is_whitespace() || "()[]`,".contains(c)) {
        if (word.starts_with("examples/") || word.starts_with("docs/"))
            && (word.ends_with(".toml") || word.ends_with(".md") || word.ends_with(".png"))
        {
            let p = repo().join(word.trim_end_matches(['.', ':']));
            assert!(p.exists(), "README.md cites `{word}`, which does not exist");
        }
    }
}

#[test]
fn the_launch_xml_in_the_docs_is_the_tested_launch_file() {
    // scripts/ros2-test.sh runs ros/aeroswarm/launch/team.launch.xml as launch_ros would; the
    // docs show its <launch> element, which must be that file's.
    let file =
        std::fs::read_to_string(repo().join("ros/aeroswarm/launch/team.launch.xml")).unwrap();
    let launch = &file[file.find("<launch>").unwrap()..];
    let doc = std::fs::read_to_string(repo().join("docs/ros2.md")).unwrap();
    let shown: Vec<(usize, String)> = blocks(&doc, "xml");
    assert_eq!(shown.len(), 1, "one XML launch example in docs/ros2.md");
    assert_eq!(shown[0].1.trim(), launch.trim());
}
