//! Small helpers on sampled signals, shared by the other analysis modules.

/// Largest magnitude `max |v|` of `values`, in the units of the input; `0.0` for an empty slice.
///
/// A NaN anywhere gives NaN, so a broken record is not reported as a small peak.
pub fn max_abs(values: &[f64]) -> f64 {
    values.iter().fold(0.0_f64, |m, &v| if m.is_nan() || v.is_nan() { f64::NAN } else { m.max(v.abs()) })
}

/// Linear interpolation of the samples `(x[i], y[i])` at `at`, clamped: below `x[0]` it returns
/// `y[0]`, above the last abscissa the last ordinate.
///
/// `x` must be ascending (repeated abscissae, a jump, take the value after the jump). If the
/// slices differ in length, the extra samples of the longer one are ignored. Empty input gives
/// `0.0`; a NaN `at` gives NaN.
pub fn interpolate(x: &[f64], y: &[f64], at: f64) -> f64 {
    let n = x.len().min(y.len());
    if n == 0 {
        return 0.0;
    }
    if at.is_nan() {
        return f64::NAN;
    }
    if at <= x[0] {
        return y[0];
    }
    if at >= x[n - 1] {
        return y[n - 1];
    }
    // First index with x[i] > at, so x[i - 1] <= at < x[i]; clamped so unsorted input cannot panic.
    let i = x[..n].partition_point(|&xi| xi <= at).clamp(1, n - 1);
    let (x0, x1, y0, y1) = (x[i - 1], x[i], y[i - 1], y[i]);
    let width = x1 - x0;
    if width > 0.0 { y0 + (y1 - y0) * (at - x0) / width } else { y1 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_abs_takes_the_largest_magnitude_of_either_sign() {
        assert_eq!(max_abs(&[1.0, -3.5, 2.0]), 3.5);
        assert_eq!(max_abs(&[0.5]), 0.5);
    }

    #[test]
    fn max_abs_of_empty_is_zero_and_nan_propagates() {
        assert_eq!(max_abs(&[]), 0.0);
        assert!(max_abs(&[1.0, f64::NAN, 2.0]).is_nan());
    }

    #[test]
    fn interpolate_is_linear_between_samples() {
        let x = [0.0, 1.0, 3.0];
        let y = [0.0, 2.0, 6.0];
        assert_eq!(interpolate(&x, &y, 0.5), 1.0);
        assert_eq!(interpolate(&x, &y, 2.0), 4.0);
        assert_eq!(interpolate(&x, &y, 1.0), 2.0);
        assert_eq!(interpolate(&x, &y, 3.0), 6.0);
    }

    #[test]
    fn interpolate_clamps_outside_the_samples() {
        let x = [1.0, 2.0];
        let y = [10.0, 20.0];
        assert_eq!(interpolate(&x, &y, -5.0), 10.0);
        assert_eq!(interpolate(&x, &y, 7.0), 20.0);
    }

    #[test]
    fn interpolate_handles_degenerate_input() {
        assert_eq!(interpolate(&[], &[], 1.0), 0.0);
        assert_eq!(interpolate(&[2.0], &[5.0], 1.0), 5.0);
        assert_eq!(interpolate(&[2.0], &[5.0], 3.0), 5.0);
        assert!(interpolate(&[0.0, 1.0], &[0.0, 1.0], f64::NAN).is_nan());
        // Mismatched lengths: the extra ordinate is ignored.
        assert_eq!(interpolate(&[0.0, 1.0], &[0.0, 1.0, 9.0], 2.0), 1.0);
        // A jump (repeated abscissa) takes the value after it.
        assert_eq!(interpolate(&[0.0, 1.0, 1.0, 2.0], &[0.0, 0.0, 1.0, 1.0], 1.0), 1.0);
    }
}
