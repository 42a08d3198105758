//! Summary statistics of timed frames, for `brickcast bench`.

/// Median, minimum, maximum and sum of a set of timings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// The middle value; for an even count, the mean of the two middle ones.
    pub median: f64,
    pub min: f64,
    pub max: f64,
    pub sum: f64,
}

impl Summary {
    /// `None` for no values.
    pub fn of(values: &[f64]) -> Option<Summary> {
        let mut v = values.to_vec();
        v.sort_by(|x, y| x.total_cmp(y));
        let n = v.len();
        let median = match n {
            0 => return None,
            _ if n % 2 == 1 => v[n / 2],
            _ => (v[n / 2 - 1] + v[n / 2]) / 2.0,
        };
        Some(Summary {
            median,
            min: v[0],
            max: v[n - 1],
            sum: v.iter().sum(),
        })
    }
}

/// The median of `values`, `None` for none.
pub fn median(values: &[f64]) -> Option<f64> {
    Summary::of(values).map(|s| s.median)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
        let s = Summary::of(&[2.0, 5.0, 1.0]).unwrap();
        assert_eq!((s.min, s.max, s.sum), (1.0, 5.0, 8.0));
    }
}
