//! `trajectories.json` read and written with its drones in parallel.
//!
//! The file is one JSON object whose `drones` array is nearly all of it (tens to hundreds of
//! megabytes for a large show), and gap-fill reads and writes it on the clock. serde_json
//! parses and prints one value on one thread, so the drones are taken as raw slices of the
//! document (`RawValue`) and parsed, or printed, side by side. The bytes are exactly
//! `serde_json::to_vec`'s, and the parse accepts exactly what the whole-document parse accepts:
//! on any error the document is parsed again whole, so the error names the line and column in
//! the file.

use aeroswarm_plan::Envelope;
use aeroswarm_plan::certify::LegProof;
use aeroswarm_plan::file::{DroneFile, TrajectoriesFile};
use rayon::prelude::*;
use serde::Serialize;
use serde_json::value::RawValue;

/// [`TrajectoriesFile`] with its drones printed (field for field, in the same order).
#[derive(Serialize)]
struct RawOut<'a> {
    format: &'a str,
    version: u32,
    frame: &'a str,
    duration_s: f64,
    limits: &'a Envelope,
    drones: Vec<Box<RawValue>>,
    #[serde(skip_serializing_if = "<[LegProof]>::is_empty")]
    proofs: &'a [LegProof],
}

/// Parses `bytes` as [`TrajectoriesFile`], as `serde_json::from_slice` would.
pub fn parse(bytes: &[u8]) -> serde_json::Result<TrajectoriesFile> {
    let fast = || -> Option<TrajectoriesFile> {
        let (span, items) = drones_array(bytes)?;
        // The rest of the document with an empty array in place of the drones: small.
        let mut rest = Vec::with_capacity(bytes.len() - (span.1 - span.0) + 2);
        rest.extend_from_slice(&bytes[..span.0]);
        rest.extend_from_slice(b"[]");
        rest.extend_from_slice(&bytes[span.1..]);
        let mut file: TrajectoriesFile = serde_json::from_slice(&rest).ok()?;
        file.drones = items
            .par_iter()
            .map(|&(a, b)| serde_json::from_slice::<DroneFile>(&bytes[a..b]))
            .collect::<serde_json::Result<Vec<_>>>()
            .ok()?;
        Some(file)
    };
    // On any error the whole document is parsed again: its error has the line and column.
    fast().map_or_else(|| serde_json::from_slice(bytes), Ok)
}

/// A byte range `[start, end)` of the document.
type Span = (usize, usize);

/// The span of the top-level `drones` array's value and of each of its elements, found by
/// scanning the JSON's strings and brackets only (no values are parsed here). `None` when the
/// document has no such array or ends inside it; whatever it returns is still parsed by serde.
///
/// Hand-written: a split at the array's top-level commas is all that is needed, and a parser
/// that skipped the elements would still read every number on one thread.
fn drones_array(bytes: &[u8]) -> Option<(Span, Vec<Span>)> {
    const KEY: &[u8] = b"\"drones\"";
    let mut depth = 0usize;
    let mut i = 0;
    let n = bytes.len();
    // Find `"drones"` `:` `[` at depth 1, outside strings.
    let open = loop {
        match *bytes.get(i)? {
            b'"' => {
                let start = i;
                i = string_end(bytes, i)?;
                if depth == 1 && &bytes[start..i] == KEY {
                    let mut j = i;
                    while j < n && ws(bytes[j]) {
                        j += 1;
                    }
                    if bytes.get(j) == Some(&b':') {
                        j += 1;
                        while j < n && ws(bytes[j]) {
                            j += 1;
                        }
                        if bytes.get(j) == Some(&b'[') {
                            break j;
                        }
                    }
                }
                continue;
            }
            b'{' | b'[' => depth += 1,
            b'}' | b']' => depth = depth.checked_sub(1)?,
            _ => {}
        }
        i += 1;
    };
    // Split the array at its own commas.
    let mut items = Vec::new();
    let (mut level, mut item) = (0usize, open + 1);
    i = open + 1;
    loop {
        match *bytes.get(i)? {
            b'"' => {
                i = string_end(bytes, i)?;
                continue;
            }
            b'{' | b'[' => level += 1,
            b',' if level == 0 => {
                items.push(trim(bytes, item, i));
                item = i + 1;
            }
            b']' if level == 0 => {
                let last = trim(bytes, item, i);
                if last.0 < last.1 || !items.is_empty() {
                    items.push(last);
                }
                return Some(((open, i + 1), items));
            }
            b'}' | b']' => level = level.checked_sub(1)?,
            _ => {}
        }
        i += 1;
    }
}

/// The index just past the string that opens at `bytes[i]` (a `"`).
fn string_end(bytes: &[u8], mut i: usize) -> Option<usize> {
    i += 1;
    loop {
        match *bytes.get(i)? {
            b'\\' => i += 2,
            b'"' => return Some(i + 1),
            _ => i += 1,
        }
    }
}

/// JSON's whitespace.
fn ws(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\n' | b'\r')
}

/// `(a, b)` without the JSON whitespace at either end.
fn trim(bytes: &[u8], mut a: usize, mut b: usize) -> (usize, usize) {
    while a < b && ws(bytes[a]) {
        a += 1;
    }
    while b > a && ws(bytes[b - 1]) {
        b -= 1;
    }
    (a, b)
}

/// `serde_json::to_vec(file)`, byte for byte.
pub fn print(file: &TrajectoriesFile) -> serde_json::Result<Vec<u8>> {
    let drones = file
        .drones
        .par_iter()
        .map(serde_json::value::to_raw_value)
        .collect::<serde_json::Result<Vec<_>>>()?;
    serde_json::to_vec(&RawOut {
        format: &file.format,
        version: file.version,
        frame: &file.frame,
        duration_s: file.duration_s,
        limits: &file.limits,
        drones,
        proofs: &file.proofs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroswarm_plan::{Plan, PlanLimits, Quintic, Separation};
    use aeroswarm_types::Vec3;

    fn file(drones: usize, proofs: bool) -> TrajectoriesFile {
        let segs = |d: usize| {
            let x = d as f64 * 2.5;
            vec![
                Quintic {
                    t0: 0.0,
                    duration_s: 4.0,
                    p0: Vec3::new(x, 0.0, 0.0),
                    p1: Vec3::new(x, 1.0 / 3.0, 10.0),
                    turn: None,
                },
                Quintic {
                    t0: 4.0,
                    duration_s: 1e-3,
                    p0: Vec3::new(x, 1.0 / 3.0, 10.0),
                    p1: Vec3::new(-x, 7.25, 1e5),
                    turn: None,
                },
            ]
        };
        let plan = Plan {
            segments: (0..drones).map(segs).collect(),
            phases: Vec::new(),
            duration_s: 4.001,
            proofs: Vec::new(),
            yaw: Vec::new(),
        };
        let env = Envelope::new(
            Separation::sphere(1.5),
            PlanLimits {
                max_speed_horizontal_mps: 8.0,
                max_speed_vertical_mps: 3.0,
                max_accel_mps2: 4.0,
            },
        );
        let mut f = TrajectoriesFile::from_plan(&plan, &env);
        if proofs {
            f.proofs.push(LegProof {
                t0: 0.0,
                duration_s: 4.0,
                start: vec![0.5; drones],
                goal: vec![-0.25; drones],
            });
        }
        f
    }

    #[test]
    fn prints_and_parses_what_serde_json_does() {
        for (n, proofs) in [(0, false), (1, true), (7, false), (300, true)] {
            let f = file(n, proofs);
            let bytes = print(&f).unwrap();
            assert_eq!(bytes, serde_json::to_vec(&f).unwrap(), "{n} drones");
            assert_eq!(parse(&bytes).unwrap(), f);
            // Pretty-printed (whitespace everywhere) parses the same.
            let pretty = serde_json::to_vec_pretty(&f).unwrap();
            assert_eq!(parse(&pretty).unwrap(), f);
            assert!(drones_array(&pretty).is_some());
        }
    }

    /// Whatever is wrong, the answer and the error (with its line and column) are the whole
    /// document's.
    #[test]
    fn bad_documents_fail_as_the_whole_parse_does() {
        let good = String::from_utf8(serde_json::to_vec_pretty(&file(3, true)).unwrap()).unwrap();
        let cases: Vec<String> = vec![
            good.replacen("\"t0\": 4.0", "\"t0\": 4.0,", 1),
            good.replacen("\"id\": 1", "\"id\": -1", 1),
            good.replacen("},\n    {\n      \"id\": 2", "}\n    {\n      \"id\": 2", 1),
            good.replacen("\"drones\": [", "\"drones\": [,", 1),
            good.replacen("\"segments\"", "\"segment\\\"s\"", 1),
            good.replacen("\"frame\"", "\"drones\": [],\n  \"frame\"", 1),
            good.replacen("\"id\": 0", "\"id\": 0, \"extra\": \"]}\"", 1),
            format!("{good} trailing"),
            good[..good.len() / 2].to_string(),
            good.replacen("\"drones\"", "\"\\u0064rones\"", 1),
        ];
        for (k, text) in cases.iter().enumerate() {
            let whole = serde_json::from_slice::<TrajectoriesFile>(text.as_bytes());
            let ours = parse(text.as_bytes());
            match (whole, ours) {
                (Ok(a), Ok(b)) => assert_eq!(a, b, "case {k}"),
                (Err(a), Err(b)) => {
                    assert_eq!(a.to_string(), b.to_string(), "case {k}");
                    assert_eq!((a.line(), a.column()), (b.line(), b.column()), "case {k}");
                }
                (a, b) => panic!("case {k}: whole {:?}, ours {:?}", a.is_ok(), b.is_ok()),
            }
        }
    }
}
