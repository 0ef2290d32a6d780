//! How a number shows in a message (the log lines of events, errors and
//! refused values, at every layer): short while it reads short, in exponent
//! form where plain digits would run to hundreds (f64::MAX, 3e-13 s).

/// A number as a log line shows it: Rust's shortest round-trip form while it
/// stays short, exponent form for huge and tiny magnitudes (f64::MAX would
/// otherwise print as 309 digits). Finite values keep every digit needed to
/// read them back.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        let a = x.abs();
        if x.is_finite() && x != 0.0 && !(1e-5..1e16).contains(&a) {
            write!(f, "{x:e}")
        } else {
            write!(f, "{x}")
        }
    }
}

/// A derived value shown for orientation, to `self.1` decimals while that
/// keeps two significant digits and the number short, else in exponent
/// form (2 sb = 2e-300 would show as 0.00).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Fixed(pub f64, pub usize);

impl std::fmt::Display for Fixed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (x, decimals) = (self.0, self.1);
        let a = x.abs();
        let smallest = 10f64.powi(1 - decimals as i32);
        if x.is_finite() && x != 0.0 && !(smallest..1e9).contains(&a) {
            write!(f, "{x:.2e}")
        } else {
            write!(f, "{x:.decimals$}")
        }
    }
}

#[cfg(test)]
mod num_tests {
    use super::{Fixed, Num};

    #[test]
    fn huge_and_tiny_numbers_print_in_exponent_form() {
        assert_eq!(Num(f64::MAX).to_string(), "1.7976931348623157e308");
        assert_eq!(Num(-1e300).to_string(), "-1e300");
        assert_eq!(Num(1e16).to_string(), "1e16");
        assert_eq!(Num(2.5e-7).to_string(), "2.5e-7");
        for x in [0.0, 1.0, -0.5, 326716.42064778646, 1e6, 9999999999999998.0, 1e-5, f64::NAN, f64::INFINITY] {
            assert_eq!(Num(x).to_string(), x.to_string(), "{x}");
        }
        for x in [f64::MAX, 1e-300, 123456789e20, f64::MIN_POSITIVE] {
            assert_eq!(Num(x).to_string().parse::<f64>().unwrap(), x);
        }
    }

    #[test]
    fn fixed_decimals_give_way_to_exponent_form_where_they_would_hide_the_value() {
        assert_eq!(Fixed(0.9311, 2).to_string(), "0.93");
        assert_eq!(Fixed(15.6, 4).to_string(), "15.6000");
        assert_eq!(Fixed(0.1, 2).to_string(), "0.10");
        assert_eq!(Fixed(0.09, 2).to_string(), "9.00e-2");
        assert_eq!(Fixed(2e-300, 2).to_string(), "2.00e-300");
        assert_eq!(Fixed(3e12, 4).to_string(), "3.00e12");
        assert_eq!(Fixed(0.0, 2).to_string(), "0.00");
    }
}
