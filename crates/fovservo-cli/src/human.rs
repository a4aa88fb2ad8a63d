//! Numbers for people: as many digits as they carry, no float dumps.

/// `v` to `n` significant digits, trailing zeros dropped; scientific
/// ("3.1e-6") outside [1e-4, 1e6).
pub fn sig(v: f64, n: usize) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v.abs() < f64::MIN_POSITIVE {
        return "0".into();
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return sci(v, n.saturating_sub(1));
    }
    let digits = (n as i32 - 1 - mag).max(0) as usize;
    // Whole numbers with more digits than asked are rounded too.
    let v = if digits == 0 {
        let p = 10f64.powi(mag + 1 - n as i32);
        (v / p).round() * p
    } else {
        v
    };
    fovservo_sim::text::trim_decimals(format!("{v:.digits$}"))
}

/// `v` in scientific notation with `d` decimals ("3.13e-6").
pub fn sci(v: f64, d: usize) -> String {
    format!("{v:.d$e}")
}

/// A plain number to six significant digits ("30", "0.05", "1.4764").
pub fn num(v: f64) -> String {
    sig(v, 6)
}

/// A rate to three significant digits with its unit ("1790 starts/s").
pub fn rate(per_second: f64, what: &str) -> String {
    format!("{} {what}/s", sig(per_second, 3))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_as_people_write_them() {
        assert_eq!(sig(23.623316654610917, 4), "23.62");
        assert_eq!(sig(-0.5249625923246866, 3), "-0.525");
        assert_eq!(sig(30.0, 6), "30");
        assert_eq!(sig(0.05, 6), "0.05");
        assert_eq!(sig(3.13e-6, 3), "3.13e-6");
        assert_eq!(sig(-1e-20, 3), "-1.00e-20");
        assert_eq!(sig(0.0, 3), "0");
        assert_eq!(rate(1793.8656, "starts"), "1790 starts/s");
        assert_eq!(sci(1e-4, 1), "1.0e-4");
    }
}
