//! Recall and precision of a detection result against a scene's ground truth.
//!
//! Per ground-truth group, every detected symmetry set is scored and the one that finds the
//! most instances is chosen (ties: higher precision, then lower index):
//! - a detected instance *lies in* a region when at least [`INSIDE_FRACTION`] of its
//!   vertices are in it;
//! - a ground-truth instance is *found* by a set when the union of the set's detected
//!   instances lying in it covers it with IoU ≥ [`MIN_IOU`] — so an instance detected in
//!   pieces still counts — and the set finds at least [`MIN_FOUND`] instances of the group
//!   (a set that matches a single instance is no symmetry);
//! - recall = found / instances; precision = the fraction of the chosen set's instance
//!   vertices (counted per instance) that lie in some instance of the group;
//! - a *false grouping* is a set (any, not only the chosen one) with a detected instance
//!   lying in an instance of the group and another lying in a distractor.

use std::fmt;

use serde::Serialize;

use crate::output::SymmetryReport;
use crate::scenes::{GroundTruth, GroupKind};

/// A detected instance lies in a region when at least this fraction of it is inside.
pub const INSIDE_FRACTION: f64 = 0.7;
/// A ground-truth instance is found when the detected pieces lying in it cover it with at
/// least this intersection over union.
pub const MIN_IOU: f64 = 0.4;
/// A set must find at least this many instances of a group to count at all.
pub const MIN_FOUND: usize = 2;

/// The score of one ground-truth group.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupEvaluation {
    /// The group's name.
    pub name: String,
    /// The group's kind.
    pub kind: GroupKind,
    /// Number of ground-truth instances.
    pub instances: usize,
    /// Instances found by the chosen set.
    pub found: usize,
    /// found / instances, in [0, 1].
    pub recall: f64,
    /// Fraction of the chosen set's instance vertices inside the group's instances, in
    /// [0, 1]; 0 when no set was chosen.
    pub precision: f64,
    /// Index of the chosen set in the report's `symmetries`; `None` when no set finds at
    /// least [`MIN_FOUND`] instances.
    pub chosen_set: Option<usize>,
    /// Number of sets mixing this group's instances with distractors.
    pub false_groupings: usize,
}

/// The scores of all ground-truth groups, in ground-truth order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvaluationReport {
    /// One entry per ground-truth group.
    pub groups: Vec<GroupEvaluation>,
}

/// Label of "no region" in the per-vertex label arrays.
const NONE: u32 = u32::MAX;

/// Per-vertex region index (instance or distractor number) over `len` vertices.
fn labels(regions: &[Vec<u32>], len: usize) -> Vec<u32> {
    let mut label = vec![NONE; len];
    for (k, region) in regions.iter().enumerate() {
        for &v in region {
            label[v as usize] = k as u32;
        }
    }
    label
}

/// The region a detected instance lies in, and how many of its vertices are in any region.
fn lies_in(vertices: &[u32], label: &[u32], counts: &mut [usize]) -> (Option<usize>, usize) {
    counts.iter_mut().for_each(|c| *c = 0);
    for &v in vertices {
        match label.get(v as usize) {
            Some(&l) if l != NONE => counts[l as usize] += 1,
            _ => {}
        }
    }
    let inside: usize = counts.iter().sum();
    let best = (0..counts.len()).max_by_key(|&k| (counts[k], std::cmp::Reverse(k)));
    let region = best.filter(|&k| {
        !vertices.is_empty() && counts[k] as f64 >= INSIDE_FRACTION * vertices.len() as f64
    });
    (region, inside)
}

/// How well one detected set explains one group.
struct SetScore {
    found: usize,
    precision: f64,
    false_grouping: bool,
}

/// Scores `detected` against `gt`.
pub fn evaluate(gt: &GroundTruth, detected: &SymmetryReport) -> EvaluationReport {
    let max_gt = gt
        .groups
        .iter()
        .flat_map(|g| &g.instances)
        .chain(&gt.distractors)
        .flatten()
        .map(|&v| v as usize + 1)
        .max()
        .unwrap_or(0);
    let len = max_gt.max(detected.input.vertices);
    let distractor_label = labels(&gt.distractors, len);
    let mut distractor_counts = vec![0; gt.distractors.len()];
    // Detected instances as sorted, duplicate-free vertex lists.
    let sets: Vec<Vec<Vec<u32>>> = detected
        .symmetries
        .iter()
        .map(|s| {
            s.instances
                .iter()
                .map(|i| {
                    let mut v = i.vertices.clone();
                    v.sort_unstable();
                    v.dedup();
                    v
                })
                .collect()
        })
        .collect();

    let groups = gt
        .groups
        .iter()
        .map(|group| {
            let label = labels(&group.instances, len);
            let mut counts = vec![0; group.instances.len()];
            let scores: Vec<SetScore> = sets
                .iter()
                .map(|set| {
                    let mut pieces: Vec<Vec<u32>> = vec![Vec::new(); group.instances.len()];
                    let (mut inside, mut total) = (0, 0);
                    let (mut in_group, mut in_distractor) = (false, false);
                    for inst in set {
                        let (region, n_inside) = lies_in(inst, &label, &mut counts);
                        inside += n_inside;
                        total += inst.len();
                        if let Some(k) = region {
                            pieces[k].extend_from_slice(inst);
                            in_group = true;
                        }
                        in_distractor |= lies_in(inst, &distractor_label, &mut distractor_counts)
                            .0
                            .is_some();
                    }
                    let found = pieces
                        .iter_mut()
                        .zip(&group.instances)
                        .map(|(piece, truth)| iou(piece, truth, &label))
                        .filter(|&x| x >= MIN_IOU)
                        .count();
                    SetScore {
                        found: if found >= MIN_FOUND { found } else { 0 },
                        precision: if total > 0 {
                            inside as f64 / total as f64
                        } else {
                            0.0
                        },
                        false_grouping: in_group && in_distractor,
                    }
                })
                .collect();
            let chosen = (0..scores.len())
                .filter(|&s| scores[s].found > 0)
                .max_by(|&a, &b| {
                    (scores[a].found, scores[a].precision)
                        .partial_cmp(&(scores[b].found, scores[b].precision))
                        .unwrap_or(std::cmp::Ordering::Equal)
                        .then(b.cmp(&a))
                });
            let instances = group.instances.len();
            let (found, precision) =
                chosen.map_or((0, 0.0), |s| (scores[s].found, scores[s].precision));
            GroupEvaluation {
                name: group.name.clone(),
                kind: group.kind,
                instances,
                found,
                recall: if instances > 0 {
                    found as f64 / instances as f64
                } else {
                    0.0
                },
                precision,
                chosen_set: chosen,
                false_groupings: scores.iter().filter(|s| s.false_grouping).count(),
            }
        })
        .collect();
    EvaluationReport { groups }
}

/// Intersection over union of the union of `pieces` with `truth`; `label` is the group's
/// per-vertex instance label (the truth's vertices all carry the same one).
fn iou(pieces: &mut Vec<u32>, truth: &[u32], label: &[u32]) -> f64 {
    let Some(&first) = truth.first() else {
        return 0.0;
    };
    pieces.sort_unstable();
    pieces.dedup();
    let own = label[first as usize];
    let inter = pieces
        .iter()
        .filter(|&&v| label.get(v as usize) == Some(&own))
        .count();
    inter as f64 / (pieces.len() + truth.len() - inter) as f64
}

impl fmt::Display for EvaluationReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<16} {:<10} {:>7} {:>7} {:>9} {:>5} {:>6}",
            "group", "kind", "found", "recall", "precision", "set", "false"
        )?;
        for g in &self.groups {
            let set = g.chosen_set.map_or("-".to_string(), |s| s.to_string());
            writeln!(
                f,
                "{:<16} {:<10} {:>7} {:>7.3} {:>9.3} {:>5} {:>6}",
                g.name,
                g.kind.to_string(),
                format!("{}/{}", g.found, g.instances),
                g.recall,
                g.precision,
                set,
                g.false_groupings
            )?;
        }
        Ok(())
    }
}
