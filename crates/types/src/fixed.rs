//! Fixed-point decimal text for the big CSV files (`trajectories.csv`, `states.csv`: millions of
//! numbers at 3–5 decimals).
//!
//! Written here because `format!("{:.4}")` formats every value exactly (arbitrary-precision
//! digit generation), which made writing a 20,000-drone plan's CSV take seconds; scaling,
//! rounding and printing the integer is several times faster. The last digit may differ from
//! the exactly rounded one by one unit when a value sits within rounding error of a tie; both
//! are within half a unit of the value, as the CSVs promise. Non-finite and very large values
//! fall back to the standard formatter.

/// Appends `x` with `decimals` (0–9) digits after the point, like `{x:.decimals$}`.
pub fn push(buf: &mut Vec<u8>, x: f64, decimals: usize) {
    const POW: [u64; 10] = [
        1,
        10,
        100,
        1_000,
        10_000,
        100_000,
        1_000_000,
        10_000_000,
        100_000_000,
        1_000_000_000,
    ];
    let d = decimals.min(9);
    let scale = POW[d] as f64;
    let scaled = (x.abs() * scale).round();
    if !x.is_finite() || scaled >= 9.0e15 || decimals > 9 {
        use std::io::Write as _;
        let _ = write!(buf, "{x:.decimals$}");
        return;
    }
    let scaled = scaled as u64;
    if x.is_sign_negative() {
        buf.push(b'-');
    }
    push_u64(buf, scaled / POW[d]);
    if d > 0 {
        buf.push(b'.');
        let frac = scaled % POW[d];
        let mut digits = [b'0'; 9];
        let mut f = frac;
        for k in (0..d).rev() {
            digits[k] = b'0' + (f % 10) as u8;
            f /= 10;
        }
        buf.extend_from_slice(&digits[..d]);
    }
}

/// Appends an unsigned integer in decimal.
pub fn push_u64(buf: &mut Vec<u8>, mut v: u64) {
    let mut digits = [0u8; 20];
    let mut k = digits.len();
    loop {
        k -= 1;
        digits[k] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    buf.extend_from_slice(&digits[k..]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn text(x: f64, d: usize) -> String {
        let mut b = Vec::new();
        push(&mut b, x, d);
        String::from_utf8(b).unwrap()
    }

    #[test]
    fn known_values() {
        for (x, d, want) in [
            (0.0, 4, "0.0000"),
            (1.5, 1, "1.5"),
            (-2.25, 3, "-2.250"),
            (123.456789, 4, "123.4568"),
            (-0.00001, 4, "-0.0000"),
            (7.0, 0, "7"),
            (1e300, 2, &format!("{:.2}", 1e300)),
            (f64::NAN, 3, "NaN"),
            (f64::NEG_INFINITY, 3, "-inf"),
        ] {
            assert_eq!(text(x, d), want, "{x} at {d} decimals");
        }
        let mut b = Vec::new();
        push_u64(&mut b, 0);
        push_u64(&mut b, 18_446_744_073_709_551_615);
        assert_eq!(b, b"018446744073709551615");
    }

    proptest! {
        /// Within one unit of the last digit of the exactly rounded text, and equal to it
        /// almost always.
        #[test]
        fn matches_the_standard_formatter(x in -1.0e6..1.0e6f64, d in 0usize..7) {
            let ours = text(x, d);
            let std = format!("{x:.d$}");
            if ours != std {
                let (a, b): (f64, f64) = (ours.parse().unwrap(), std.parse().unwrap());
                prop_assert!((a - b).abs() <= 1.000001 * 10f64.powi(-(d as i32)), "{ours} vs {std}");
            }
        }
    }
}
