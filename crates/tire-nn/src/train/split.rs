//! The train / validation / test split and the cross-validation folds, by rows (the paper's
//! recipe) or by whole groups ([`TrainConfig::groups`]).

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::{LabelledVector, TrainConfig, TrainError};

/// Mixed into the seed of the split's shuffle, by rows or by groups, so that it draws apart
/// from the folds' shuffle and the initialisation.
const SPLIT_SALT: u64 = 0x5_1A1D;
/// Mixed into the seed of the cross-validation folds' shuffle.
const FOLD_SALT: u64 = 0xF01D;

/// Indices of the train / validation / test splits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Training rows.
    pub train: Vec<usize>,
    /// Validation rows (early stopping / weight selection).
    pub validation: Vec<usize>,
    /// Held-out test rows.
    pub test: Vec<usize>,
}

/// Shuffles `0..n` with `seed` and cuts it by `fractions` (train, validation; test = rest).
pub fn split_indices(n: usize, fractions: [f64; 3], seed: u64) -> Split {
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ SPLIT_SALT));
    let n_train = (n as f64 * fractions[0]).round() as usize;
    let n_val = ((n as f64 * fractions[1]).round() as usize).min(n - n_train.min(n));
    let n_train = n_train.min(n);
    Split {
        train: idx[..n_train].to_vec(),
        validation: idx[n_train..n_train + n_val].to_vec(),
        test: idx[n_train + n_val..].to_vec(),
    }
}

/// Per-row fold numbers for k-fold CV: a seeded shuffle dealt round-robin into `k` folds.
pub fn fold_assignment(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ FOLD_SALT));
    let mut fold = vec![0; n];
    for (pos, &row) in idx.iter().enumerate() {
        fold[row] = pos % k.max(1);
    }
    fold
}

/// Distinct groups in first-appearance order, with their rows.
fn group_rows(groups: &[usize]) -> Vec<Vec<usize>> {
    let mut index = BTreeMap::new();
    let mut out: Vec<Vec<usize>> = Vec::new();
    for (row, g) in groups.iter().enumerate() {
        let k = *index.entry(*g).or_insert_with(|| {
            out.push(Vec::new());
            out.len() - 1
        });
        out[k].push(row);
    }
    out
}

/// The rows of each group, groups in a shuffle seeded with `seed`; `too_few(found)` is the
/// error text when there are fewer than `needed` groups.
fn shuffled_groups(
    groups: &[usize],
    needed: usize,
    seed: u64,
    too_few: impl FnOnce(usize) -> String,
) -> Result<Vec<Vec<usize>>, TrainError> {
    let mut by_group = group_rows(groups);
    if by_group.len() < needed {
        return Err(TrainError::Groups {
            what: too_few(by_group.len()),
        });
    }
    by_group.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    Ok(by_group)
}

/// The train / validation / test split by whole groups: the groups (`groups[row]`) are
/// shuffled with `seed`, then dealt from the end of that order to the test split until it
/// holds at least its fraction of the rows, then likewise to validation; the rest train.
/// Each split with a fraction > 0 gets at least one group, and training keeps at least one.
/// Row indices within each split are in ascending order.
pub fn split_groups(groups: &[usize], fractions: [f64; 3], seed: u64) -> Result<Split, TrainError> {
    let needed = 1 + usize::from(fractions[1] > 0.0) + usize::from(fractions[2] > 0.0);
    let by_group = shuffled_groups(groups, needed, seed ^ SPLIT_SALT, |found| {
        format!(
            "{found} group(s), need at least {needed} (one each for training, validation and test)"
        )
    })?;
    let n = groups.len() as f64;
    let mut test = Vec::new();
    let mut validation = Vec::new();
    let mut rest = by_group.len();
    for (list, fraction, reserve) in [
        (&mut test, fractions[2], 1 + usize::from(fractions[1] > 0.0)),
        (&mut validation, fractions[1], 1),
    ] {
        if fraction <= 0.0 {
            continue;
        }
        while rest > reserve && (list.is_empty() || (list.len() as f64) < fraction * n) {
            rest -= 1;
            list.extend_from_slice(&by_group[rest]);
        }
    }
    let mut train: Vec<usize> = by_group[..rest].concat();
    for v in [&mut train, &mut validation, &mut test] {
        v.sort_unstable();
    }
    Ok(Split {
        train,
        validation,
        test,
    })
}

/// Per-row fold numbers for k-fold CV by whole groups: the groups are shuffled with `seed`
/// and each, in that order, joins the fold holding the fewest rows so far, so every group
/// lies in exactly one fold and the folds stay near equal in size.
pub fn group_fold_assignment(
    groups: &[usize],
    k: usize,
    seed: u64,
) -> Result<Vec<usize>, TrainError> {
    let by_group = shuffled_groups(groups, k, seed ^ FOLD_SALT, |found| {
        format!(
            "{k}-fold cross-validation needs at least {k} groups, found {found} (lower --folds)"
        )
    })?;
    let mut sizes = vec![0usize; k];
    let mut fold = vec![0; groups.len()];
    for rows in &by_group {
        let f = (0..k).min_by_key(|&f| (sizes[f], f)).unwrap_or(0);
        sizes[f] += rows.len();
        for &r in rows {
            fold[r] = f;
        }
    }
    Ok(fold)
}

/// The split [`train`] uses: by rows, or by groups when [`TrainConfig::groups`] is set.
pub(super) fn split_for(
    data: &[LabelledVector],
    config: &TrainConfig,
) -> Result<Split, TrainError> {
    match &config.groups {
        None => Ok(split_indices(data.len(), config.split, config.seed)),
        Some(g) => split_groups(checked_groups(g, data.len())?, config.split, config.seed),
    }
}

/// The fold of each row for cross-validation and ablation: by rows, or by groups.
pub(super) fn folds_for(
    data: &[LabelledVector],
    config: &TrainConfig,
) -> Result<Vec<usize>, TrainError> {
    match &config.groups {
        None => Ok(fold_assignment(data.len(), config.folds, config.seed)),
        Some(g) => group_fold_assignment(checked_groups(g, data.len())?, config.folds, config.seed),
    }
}

fn checked_groups(groups: &[usize], rows: usize) -> Result<&[usize], TrainError> {
    if groups.len() == rows {
        Ok(groups)
    } else {
        Err(TrainError::Groups {
            what: format!("{} group entries for {rows} rows", groups.len()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_is_a_partition() {
        let s = split_indices(1200, [0.7, 0.1, 0.2], 3);
        assert_eq!(
            (s.train.len(), s.validation.len(), s.test.len()),
            (840, 120, 240)
        );
        let mut all: Vec<_> = s
            .train
            .iter()
            .chain(&s.validation)
            .chain(&s.test)
            .copied()
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..1200).collect::<Vec<_>>());
    }

    #[test]
    fn folds_are_balanced() {
        let f = fold_assignment(105, 10, 1);
        for k in 0..10 {
            let n = f.iter().filter(|&&x| x == k).count();
            assert!(n == 10 || n == 11);
        }
    }
}
