//! Numbers as text for reports.

/// A number formatted with a fixed count of decimals, its trailing zeros
/// (and then a trailing point) dropped, and "-0" read as "0": `"1.2500"`
/// gives `"1.25"`, `"30.000"` gives `"30"`, `"-0.000"` gives `"0"`.
pub fn trim_decimals(s: String) -> String {
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::trim_decimals;

    #[test]
    fn trailing_zeros_and_negative_zero_go() {
        assert_eq!(trim_decimals("1.2500".into()), "1.25");
        assert_eq!(trim_decimals("30.000".into()), "30");
        assert_eq!(trim_decimals("-0.000".into()), "0");
        assert_eq!(trim_decimals("-0".into()), "0");
        // No decimal point: zeros of the whole part stay.
        assert_eq!(trim_decimals("1200".into()), "1200");
        assert_eq!(trim_decimals("-2.0".into()), "-2");
    }
}
