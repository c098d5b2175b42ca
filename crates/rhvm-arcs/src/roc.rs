//! ROC curves, AUC and confusion counts (thesis §6.4, Fig. 6.9).

use crate::{ArcsError, Result};
use serde::{Deserialize, Serialize};

/// One point of a ROC curve: predicting positive when `score >= threshold`
/// gives these rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RocPoint {
    /// Decision threshold (`+∞` for the first point, nothing positive).
    pub threshold: f64,
    /// False-positive rate (1 − specificity).
    pub fpr: f64,
    /// True-positive rate (sensitivity, recall).
    pub tpr: f64,
}

fn check_scores(scores: &[f64], labels: &[bool]) -> Result<(usize, usize)> {
    if scores.len() != labels.len() {
        return Err(ArcsError::LabelCount { labels: labels.len(), rows: scores.len() });
    }
    if let Some(i) = scores.iter().position(|s| s.is_nan()) {
        return Err(ArcsError::NonFinite { row: i, col: 0 });
    }
    let pos = labels.iter().filter(|&&l| l).count();
    let neg = labels.len() - pos;
    if pos == 0 {
        return Err(ArcsError::NoPositives);
    }
    if neg == 0 {
        return Err(ArcsError::NoNegatives);
    }
    Ok((pos, neg))
}

/// The ROC curve of `scores` (higher = more positive) against `labels`:
/// one point per distinct score, from (0, 0) to (1, 1), in increasing FPR.
///
/// # Errors
/// [`ArcsError::LabelCount`] for different lengths, [`ArcsError::NonFinite`]
/// for a NaN score, [`ArcsError::NoPositives`] / [`ArcsError::NoNegatives`].
pub fn roc_curve(scores: &[f64], labels: &[bool]) -> Result<Vec<RocPoint>> {
    let (pos, neg) = check_scores(scores, labels)?;
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    let mut out = Vec::with_capacity(order.len() + 1);
    out.push(RocPoint { threshold: f64::INFINITY, fpr: 0.0, tpr: 0.0 });
    let (mut tp, mut fp) = (0usize, 0usize);
    let mut k = 0;
    while k < order.len() {
        let t = scores[order[k]];
        while k < order.len() && scores[order[k]] == t {
            if labels[order[k]] {
                tp += 1;
            } else {
                fp += 1;
            }
            k += 1;
        }
        out.push(RocPoint { threshold: t, fpr: fp as f64 / neg as f64, tpr: tp as f64 / pos as f64 });
    }
    Ok(out)
}

/// Area under a ROC curve by the trapezoidal rule.
#[must_use]
pub fn auc(curve: &[RocPoint]) -> f64 {
    curve.windows(2).map(|w| (w[1].fpr - w[0].fpr) * (w[1].tpr + w[0].tpr) / 2.0).sum()
}

/// AUC of `scores` against `labels` (the Mann–Whitney statistic, ties
/// counted one half).
///
/// # Errors
/// As [`roc_curve`].
pub fn auc_from_scores(scores: &[f64], labels: &[bool]) -> Result<f64> {
    Ok(auc(&roc_curve(scores, labels)?))
}

/// Confusion counts at a threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Confusion {
    /// True positives.
    pub tp: usize,
    /// False positives.
    pub fp: usize,
    /// True negatives.
    pub tn: usize,
    /// False negatives.
    pub fn_: usize,
}

impl Confusion {
    /// Counts predictions `score >= threshold` against `labels`.
    #[must_use]
    pub fn at_threshold(scores: &[f64], labels: &[bool], threshold: f64) -> Self {
        let mut c = Self::default();
        for (&s, &l) in scores.iter().zip(labels) {
            match (s >= threshold, l) {
                (true, true) => c.tp += 1,
                (true, false) => c.fp += 1,
                (false, false) => c.tn += 1,
                (false, true) => c.fn_ += 1,
            }
        }
        c
    }
    /// True-positive rate (0 if there are no positives).
    #[must_use]
    pub fn tpr(&self) -> f64 {
        ratio(self.tp, self.tp + self.fn_)
    }
    /// True-negative rate (0 if there are no negatives).
    #[must_use]
    pub fn tnr(&self) -> f64 {
        ratio(self.tn, self.tn + self.fp)
    }
    /// Mean of TPR and TNR.
    #[must_use]
    pub fn balanced_accuracy(&self) -> f64 {
        (self.tpr() + self.tnr()) / 2.0
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// How the operating threshold is chosen on the training data's
/// out-of-fold decision values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum OperatingRule {
    /// The SVM's own boundary, `f(x) = 0`.
    Zero,
    /// Maximise Youden's J = TPR + TNR − 1.
    Youden,
    /// Highest TPR with TNR at least this value (in `[0, 1]`).
    MinTnr(f64),
}

/// Picks a threshold on `scores` by `rule`; returns the threshold and its
/// confusion counts.
///
/// # Errors
/// As [`roc_curve`]; [`ArcsError::InvalidParameter`] for `MinTnr` outside `[0, 1]`.
pub fn choose_threshold(scores: &[f64], labels: &[bool], rule: OperatingRule) -> Result<(f64, Confusion)> {
    let curve = roc_curve(scores, labels)?;
    let t = match rule {
        OperatingRule::Zero => 0.0,
        OperatingRule::Youden => {
            let best = curve
                .iter()
                .skip(1)
                .max_by(|a, b| (a.tpr - a.fpr).total_cmp(&(b.tpr - b.fpr)))
                .copied()
                .unwrap_or(curve[0]);
            midpoint_below(scores, best.threshold)
        }
        OperatingRule::MinTnr(min) => {
            if !(0.0..=1.0).contains(&min) {
                return Err(ArcsError::InvalidParameter {
                    name: "MinTnr",
                    reason: format!("must lie in [0, 1], got {min}"),
                });
            }
            let best = curve
                .iter()
                .skip(1)
                .filter(|p| 1.0 - p.fpr >= min - 1e-12)
                .max_by(|a, b| a.tpr.total_cmp(&b.tpr))
                .copied();
            match best {
                Some(p) => midpoint_below(scores, p.threshold),
                None => scores.iter().copied().fold(f64::NEG_INFINITY, f64::max) + 1.0,
            }
        }
    };
    Ok((t, Confusion::at_threshold(scores, labels, t)))
}

/// A threshold halfway between `t` (a score) and the next lower score, so
/// that it separates the same sets but is robust to small shifts.
fn midpoint_below(scores: &[f64], t: f64) -> f64 {
    let next = scores.iter().copied().filter(|&s| s < t).fold(f64::NEG_INFINITY, f64::max);
    if next.is_finite() { (t + next) / 2.0 } else { t - 1.0 }
}
