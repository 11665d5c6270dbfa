//! The ROS 2 interface package `ros/aeroswarm` against the types the nodes send: every own
//! message has its `.msg` file with the same fields and no stale file is left, CMakeLists.txt
//! generates exactly those files with the packages they use, and package.xml declares what
//! `rosidl` needs (REP 149 format 3, the `rosidl_interface_packages` group) and every package
//! a field refers to. No ROS is installed here, so the rules are those colcon and rosidl apply,
//! checked on the files.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use aeroswarm_ros2::msgs::{Message, SwarmTask, own_interfaces};

fn package() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../ros/aeroswarm")
}

fn read(rel: &str) -> String {
    let p = package().join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The `.msg` files of the package: stem → text.
fn msg_files() -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = std::fs::read_dir(package().join("msg"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "msg"))
        .map(|p| {
            (
                p.file_stem().unwrap().to_string_lossy().into_owned(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// A `.msg` text without comments and blank lines, one field per line.
fn fields(text: &str) -> String {
    text.lines()
        .map(|l| l.split('#').next().unwrap().trim_end())
        .filter(|l| !l.trim().is_empty())
        .map(|l| format!("{l}\n"))
        .collect()
}

/// Other packages a `.msg` text refers to (`geometry_msgs` of `geometry_msgs/Point
/// position`; a type of the package itself, `aeroswarm/RelativeMeasurement`, is no dependency).
fn referenced_packages(text: &str) -> BTreeSet<String> {
    fields(text)
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .filter_map(|ty| ty.split_once('/').map(|(p, _)| p.to_string()))
        .filter(|p| p != SwarmTask::PACKAGE)
        .collect()
}

/// The text between `<tag>` and `</tag>`, for every occurrence.
fn tags(xml: &str, tag: &str) -> Vec<String> {
    let (open, close) = (format!("<{tag}>"), format!("</{tag}>"));
    xml.split(&open)
        .skip(1)
        .filter_map(|s| s.split_once(&close).map(|(v, _)| v.trim().to_string()))
        .collect()
}

#[test]
fn every_own_message_has_its_msg_file_with_the_same_fields_and_no_other() {
    let own = own_interfaces();
    let files = msg_files();
    let stems: Vec<&str> = files.iter().map(|(s, _)| s.as_str()).collect();
    let mut names: Vec<&str> = own.iter().map(|o| o.name).collect();
    names.sort();
    assert_eq!(stems, names, "msg/ holds exactly the own types");
    for o in &own {
        let (_, text) = files.iter().find(|(s, _)| s == o.name).unwrap();
        assert_eq!(fields(text), o.definition, "msg/{}.msg", o.name);
        assert_eq!(o.full_name, format!("aeroswarm/msg/{}", o.name));
        // rosidl: a message name is CamelCase, a field name lower snake case, a constant
        // (`uint8 NAME=value`) upper snake case.
        assert!(o.name.starts_with(|c: char| c.is_ascii_uppercase()));
        for l in fields(text).lines() {
            let name = l.split_whitespace().nth(1).unwrap();
            if let Some((constant, value)) = name.split_once('=') {
                assert!(
                    constant.starts_with(|c: char| c.is_ascii_uppercase())
                        && constant
                            .chars()
                            .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
                        && !value.is_empty(),
                    "msg/{}.msg: constant `{name}`",
                    o.name
                );
                continue;
            }
            assert!(
                name.starts_with(|c: char| c.is_ascii_lowercase())
                    && name
                        .chars()
                        .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_'),
                "msg/{}.msg: field `{name}`",
                o.name
            );
        }
    }
}

#[test]
fn cmakelists_generates_exactly_the_msg_files_with_their_dependencies() {
    let cmake = read("CMakeLists.txt");
    assert!(cmake.contains(&format!("project({})", SwarmTask::PACKAGE)));
    let block = cmake
        .split("rosidl_generate_interfaces(${PROJECT_NAME}")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .expect("a rosidl_generate_interfaces call");
    let (files_part, deps_part) = block.split_once("DEPENDENCIES").expect("DEPENDENCIES");
    let listed: Vec<String> = files_part
        .split_whitespace()
        .map(|f| f.trim_matches('"').to_string())
        .collect();
    let want: Vec<String> = msg_files()
        .iter()
        .map(|(s, _)| format!("msg/{s}.msg"))
        .collect();
    assert_eq!(listed, want);
    let deps: BTreeSet<String> = deps_part.split_whitespace().map(String::from).collect();
    let used: BTreeSet<String> = msg_files()
        .iter()
        .flat_map(|(_, t)| referenced_packages(t))
        .collect();
    assert_eq!(deps, used, "DEPENDENCIES are the packages the fields use");
    for p in &used {
        assert!(
            cmake.contains(&format!("find_package({p} REQUIRED)")),
            "{p}"
        );
    }
    assert!(cmake.contains("find_package(rosidl_default_generators REQUIRED)"));
    assert!(cmake.contains("ament_package()"));
}

#[test]
fn package_xml_declares_an_interface_package_and_every_dependency() {
    let xml = read("package.xml");
    assert!(xml.contains("<package format=\"3\">"));
    assert_eq!(tags(&xml, "name"), vec![SwarmTask::PACKAGE.to_string()]);
    assert_eq!(
        tags(&xml, "member_of_group"),
        vec!["rosidl_interface_packages"]
    );
    let buildtool = tags(&xml, "buildtool_depend");
    for t in ["ament_cmake", "rosidl_default_generators"] {
        assert!(buildtool.iter().any(|b| b == t), "buildtool_depend {t}");
    }
    assert!(
        tags(&xml, "exec_depend")
            .iter()
            .any(|d| d == "rosidl_default_runtime")
    );
    assert_eq!(tags(&xml, "build_type"), vec!["ament_cmake"]);
    let depends: BTreeSet<String> = tags(&xml, "depend").into_iter().collect();
    let used: BTreeSet<String> = msg_files()
        .iter()
        .flat_map(|(_, t)| referenced_packages(t))
        .collect();
    assert_eq!(depends, used);
    // REP 144: a package name is lower case letters, digits and underscores, from a letter.
    let name = SwarmTask::PACKAGE;
    assert!(name.starts_with(|c: char| c.is_ascii_lowercase()));
    assert!(
        name.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    );
}

#[test]
fn the_checks_catch_a_changed_field() {
    // The comparison is of fields, not of text: a renamed field is a difference, a comment
    // is not.
    assert_eq!(
        fields("# c\nint32 a  # x\n\nfloat64 b\n"),
        "int32 a\nfloat64 b\n"
    );
    assert_ne!(fields("int32 a\n"), fields("int32 b\n"));
    assert_eq!(
        referenced_packages(
            "std_msgs/Header header\ngeometry_msgs/Point[] p\naeroswarm/TwistArray t\nuint8 k\n"
        ),
        ["geometry_msgs", "std_msgs"].map(String::from).into()
    );
}

#[test]
fn the_package_installs_the_node_wrapper_and_the_launch_files() {
    let cmake = read("CMakeLists.txt");
    assert!(
        cmake.contains("install(PROGRAMS scripts/aeroswarm_node DESTINATION lib/${PROJECT_NAME})")
    );
    assert!(cmake.contains("install(DIRECTORY launch DESTINATION share/${PROJECT_NAME})"));
    let wrapper = package().join("scripts/aeroswarm_node");
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&wrapper).unwrap().permissions().mode();
    assert!(mode & 0o111 != 0, "aeroswarm_node is executable");
    assert!(read("scripts/aeroswarm_node").starts_with("#!/bin/sh\n"));
    for f in ["launch/team.launch.xml", "launch/team.launch.py"] {
        let text = read(f);
        assert!(
            text.contains("aeroswarm_node") && text.contains("team_a"),
            "{f}"
        );
    }
    assert!(
        tags(&read("package.xml"), "exec_depend")
            .iter()
            .any(|d| d == "launch_ros")
    );
}
