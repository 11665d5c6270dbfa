//! Reading point files for the examples: CSV with an `x,y,z` header, errors that say where.

use aeroswarm_types::Vec3;

/// The points of `path`; an error names the file, the line and what is wrong.
pub fn read(path: &str) -> Result<Vec<Vec3>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{path}:{}: {e}: `{line}`", i + 1))?;
        if v.len() != 3 || !v.iter().all(|c| c.is_finite()) {
            return Err(format!(
                "{path}:{}: expected three finite numbers x,y,z",
                i + 1
            ));
        }
        out.push(Vec3::new(v[0], v[1], v[2]));
    }
    Ok(out)
}
