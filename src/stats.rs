//! Order statistics for reports: medians and quartiles over the finite values of a sample, the
//! way the benchmarks and the trainer's score summarize trials (failed trials carry no value).

use std::collections::BTreeMap;

/// The `q`-quantile (0 ≤ q ≤ 1) of the finite values of `values`, linearly interpolated
/// between order statistics; None when there are none.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let position = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let (lo, hi) = (position.floor() as usize, position.ceil() as usize);
    let w = position - lo as f64;
    Some((1.0 - w) * v[lo] + w * v[hi])
}

/// The median of the finite values of `values`; None when there are none.
pub fn median(values: &[f64]) -> Option<f64> {
    quantile(values, 0.5)
}

/// The median of the finite values under each key of `pairs` (a key with none is absent): the
/// baseline's median per instance, which regrets and scores compare a trial with.
pub fn medians_by_key<K: Ord>(pairs: impl IntoIterator<Item = (K, f64)>) -> BTreeMap<K, f64> {
    let mut groups: BTreeMap<K, Vec<f64>> = BTreeMap::new();
    for (key, value) in pairs {
        groups.entry(key).or_default().push(value);
    }
    groups
        .into_iter()
        .filter_map(|(key, values)| Some((key, median(&values)?)))
        .collect()
}

/// Median and quartiles of a sample: how reports give a value with its spread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// 25 % quantile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// 75 % quantile.
    pub q3: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Number of finite values.
    pub count: usize,
}

impl Spread {
    /// The spread of the finite values of `values`; None when there are none.
    pub fn of(values: &[f64]) -> Option<Spread> {
        Some(Spread {
            q1: quantile(values, 0.25)?,
            median: quantile(values, 0.5)?,
            q3: quantile(values, 0.75)?,
            min: quantile(values, 0.0)?,
            max: quantile(values, 1.0)?,
            count: values.iter().filter(|x| x.is_finite()).count(),
        })
    }
}

/// A 95 % interval for the median of a sample that comes in groups (a bench row's regrets, one
/// group per instance): the 2.5 % and 97.5 % quantiles of the medians of `resamples` bootstrap
/// resamples that draw whole groups with replacement — or, with a single group, its values —
/// from `seed`, so the same sample always gets the same interval. Trials on one instance share
/// its difficulty, so drawing instances rather than trials keeps the interval from claiming more
/// certainty than the instances give: it says how far the median could move on other instances
/// drawn alike. None when there is no finite value.
pub fn median_interval(groups: &[Vec<f64>], resamples: usize, seed: u64) -> Option<(f64, f64)> {
    use rand::RngExt;
    let groups: Vec<Vec<f64>> = groups
        .iter()
        .map(|g| {
            g.iter()
                .copied()
                .filter(|x| x.is_finite())
                .collect::<Vec<_>>()
        })
        .filter(|g| !g.is_empty())
        .collect();
    let units: Vec<&[f64]> = match groups.as_slice() {
        [] => return None,
        [only] => only.chunks(1).collect(),
        many => many.iter().map(Vec::as_slice).collect(),
    };
    let mut rng = crate::seed::rng_for(seed, 0);
    let mut pooled = Vec::new();
    let medians: Vec<f64> = (0..resamples.max(1))
        .filter_map(|_| {
            pooled.clear();
            for _ in 0..units.len() {
                pooled.extend_from_slice(units[rng.random_range(0..units.len())]);
            }
            median(&pooled)
        })
        .collect();
    Some((quantile(&medians, 0.025)?, quantile(&medians, 0.975)?))
}

/// Spearman's rank correlation of paired samples (ties get their mean rank): how well one
/// measure orders the runs as the other does (1: the same order), e.g. work units against wall
/// time. None for fewer than two pairs or a constant sample.
pub fn rank_correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    fn ranks(v: &[f64]) -> Vec<f64> {
        let mut order: Vec<usize> = (0..v.len()).collect();
        order.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut ranks = vec![0.0; v.len()];
        let mut start = 0;
        while start < order.len() {
            let mut end = start + 1;
            while end < order.len() && v[order[end]] == v[order[start]] {
                end += 1;
            }
            let mean = (start + end - 1) as f64 / 2.0;
            for &k in &order[start..end] {
                ranks[k] = mean;
            }
            start = end;
        }
        ranks
    }
    let n = a.len().min(b.len());
    if n < 2 {
        return None;
    }
    let (ra, rb) = (ranks(&a[..n]), ranks(&b[..n]));
    let mean = (n - 1) as f64 / 2.0;
    let (mut cov, mut va, mut vb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        cov += (x - mean) * (y - mean);
        va += (x - mean) * (x - mean);
        vb += (y - mean) * (y - mean);
    }
    (va > 0.0 && vb > 0.0).then(|| cov / (va * vb).sqrt())
}

#[cfg(test)]
mod tests {
    use super::rank_correlation;

    #[test]
    fn rank_correlation_orders_and_ties() {
        assert_eq!(
            rank_correlation(&[1.0, 2.0, 3.0], &[10.0, 20.0, 35.0]),
            Some(1.0)
        );
        assert_eq!(
            rank_correlation(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]),
            Some(-1.0)
        );
        assert_eq!(rank_correlation(&[1.0, 1.0], &[1.0, 2.0]), None);
        assert_eq!(rank_correlation(&[1.0], &[1.0]), None);
        // Ties share their mean rank: ranks (0, 1.5, 1.5, 3) against (0, 1, 2, 3).
        let r = rank_correlation(&[1.0, 2.0, 2.0, 4.0], &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((r - 4.5 / (4.5f64 * 5.0).sqrt()).abs() < 1e-12, "{r}");
    }

    use super::*;

    #[test]
    fn medians_per_key_skip_keys_without_finite_values() {
        let m = medians_by_key([(2, 4.0), (1, 1.0), (2, 8.0), (1, 3.0), (3, f64::NAN)]);
        assert_eq!(m.into_iter().collect::<Vec<_>>(), vec![(1, 2.0), (2, 6.0)]);
    }

    #[test]
    fn median_intervals_resample_whole_groups_reproducibly() {
        // Ten instances, ten trials each that agree within the instance (levels −45, −35, …, 45):
        // the interval holds the median (0) and stays within the levels.
        let groups: Vec<Vec<f64>> = (0..10).map(|i| vec![10.0 * i as f64 - 45.0; 10]).collect();
        let (low, high) = median_interval(&groups, 2000, 7).unwrap();
        assert!(low < 0.0 && high > 0.0, "{low} {high}");
        assert!(low >= -45.0 && high <= 45.0, "{low} {high}");
        assert_eq!(median_interval(&groups, 2000, 7), Some((low, high)));
        // Resampling trials instead (one group of the same hundred values) claims more certainty.
        let one = vec![groups.concat()];
        let (l1, h1) = median_interval(&one, 2000, 7).unwrap();
        assert!(h1 - l1 < high - low, "{l1} {h1} against {low} {high}");
        // Identical instances leave no doubt; NaN and empty groups carry nothing.
        let same = vec![vec![3.0, f64::NAN], vec![3.0], vec![]];
        assert_eq!(median_interval(&same, 100, 1), Some((3.0, 3.0)));
        assert_eq!(median_interval(&[vec![f64::NAN]], 100, 1), None);
        assert_eq!(median_interval(&[], 100, 1), None);
    }

    #[test]
    fn medians_of_odd_and_even_samples() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn non_finite_values_are_ignored() {
        assert_eq!(median(&[f64::NAN, 5.0, f64::INFINITY, 1.0]), Some(3.0));
        assert_eq!(median(&[f64::NAN]), None);
    }

    #[test]
    fn quartiles_interpolate() {
        let s = Spread::of(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!(
            (s.min, s.q1, s.median, s.q3, s.max),
            (1.0, 2.0, 3.0, 4.0, 5.0)
        );
        assert_eq!(s.count, 5);
        assert_eq!(quantile(&[0.0, 10.0], 0.25), Some(2.5));
    }
}
