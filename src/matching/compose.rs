//! Carrying instances found by a later pass into an earlier set (completion passes, see
//! [`crate::Analysis::symmetries`]).
//!
//! A later pass matches what is left of the graph together with the start instance of every
//! set already found. When one of its sets maps that start instance (the *via* instance)
//! onto leftover copies, the copies' maps are composed through it: start-instance element
//! x of the earlier set is the via instance's image of some element y of the later set's
//! start instance, and y maps onto the copy, so x maps onto the copy. Edge correspondences
//! compose by joining on y's edge (with feature skipping they are many-to-many), their
//! reversal and the mirrored bit by exclusive or.

use std::collections::HashMap;

use super::{DiscreteInstance, EdgeCorrespondence, InstanceSet, MatchingOptions};

/// The maps from `earlier`'s start instance onto `later`'s instances `targets`, composed
/// through `later.instances[via]`, which lies on `earlier`'s start instance. Maps with fewer
/// than `opts.k_min` vertex correspondences are left out, and so are fragments: maps of
/// fewer vertices and edges than `opts.min_relative_size` of the start instance's (as the
/// matching's own filter; a 5-vertex piece of a leaf otherwise joined its set).
pub fn compose_through(
    earlier: &InstanceSet,
    later: &InstanceSet,
    via: usize,
    targets: &[usize],
    opts: &MatchingOptions,
) -> Vec<DiscreteInstance> {
    let start = &earlier.instances[0];
    let whole = (start.vertices.len() + start.edges.len()) as f64;
    let via = &later.instances[via];
    targets
        .iter()
        .filter_map(|&t| {
            let target = &later.instances[t];
            let image: HashMap<u32, u32> = target.vertices.iter().copied().collect();
            let mut vertices: Vec<(u32, u32)> = via
                .vertices
                .iter()
                .filter(|(_, x)| start.vertices.binary_search_by_key(x, |p| p.0).is_ok())
                .filter_map(|&(y, x)| image.get(&y).map(|&w| (x, w)))
                .collect();
            vertices.sort_unstable();
            if vertices.len() < opts.k_min {
                return None;
            }
            let mut edges: Vec<EdgeCorrespondence> = via
                .edges
                .iter()
                .filter(|v| start.edges.iter().any(|s| s.start_edge == v.edge))
                .flat_map(|v| {
                    target
                        .edges
                        .iter()
                        .filter(move |t| t.start_edge == v.start_edge)
                        .map(move |t| EdgeCorrespondence {
                            start_edge: v.edge,
                            edge: t.edge,
                            reversed: v.reversed != t.reversed,
                        })
                })
                .collect();
            edges.sort_unstable();
            edges.dedup();
            if ((vertices.len() + edges.len()) as f64) < opts.min_relative_size * whole {
                return None;
            }
            Some(DiscreteInstance {
                mirrored: via.mirrored != target.mirrored,
                vertices,
                edges,
            })
        })
        .collect()
}

impl InstanceSet {
    /// Renames every edge index `e` to `ids[e]` (from a subgraph's edges to the full
    /// graph's; `ids` ascending, so the correspondences stay sorted).
    pub fn relabel_edges(&mut self, ids: &[u32]) {
        for inst in &mut self.instances {
            for e in &mut inst.edges {
                e.start_edge = ids[e.start_edge as usize];
                e.edge = ids[e.edge as usize];
            }
        }
    }

    /// The feature edges instance `k` maps onto (its own side of each correspondence).
    pub fn instance_edges(&self, k: usize) -> impl Iterator<Item = u32> + '_ {
        self.instances[k].edges.iter().map(|e| e.edge)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn instance(
        mirrored: bool,
        vertices: &[(u32, u32)],
        edges: &[(u32, u32, bool)],
    ) -> DiscreteInstance {
        DiscreteInstance {
            mirrored,
            vertices: vertices.to_vec(),
            edges: edges
                .iter()
                .map(|&(start_edge, edge, reversed)| EdgeCorrespondence {
                    start_edge,
                    edge,
                    reversed,
                })
                .collect(),
        }
    }

    /// Options with these two filters.
    fn filter(k_min: usize, min_relative_size: f64) -> MatchingOptions {
        MatchingOptions {
            k_min,
            min_relative_size,
            ..MatchingOptions::default()
        }
    }

    fn set(instances: Vec<DiscreteInstance>) -> InstanceSet {
        InstanceSet {
            score: 1.0,
            instances,
        }
    }

    /// The earlier set's start instance: vertices 0, 1, 2 and edges 10 (0–1), 11 (1–2).
    fn earlier() -> InstanceSet {
        let start = instance(
            false,
            &[(0, 0), (1, 1), (2, 2)],
            &[(10, 10, false), (11, 11, false)],
        );
        let copy = instance(
            false,
            &[(0, 3), (1, 4), (2, 5)],
            &[(10, 12, false), (11, 13, false)],
        );
        set(vec![start, copy])
    }

    #[test]
    fn a_later_start_instance_mapped_onto_the_earlier_one_is_carried_over_inverted() {
        // The later set starts on a leftover copy (5, 6, 7 / 20, 21); its instance 1 maps it
        // mirrored onto the earlier start instance, edge 21 reversed.
        let leftover = instance(
            false,
            &[(5, 5), (6, 6), (7, 7)],
            &[(20, 20, false), (21, 21, false)],
        );
        let via = instance(
            true,
            &[(5, 0), (6, 1), (7, 2)],
            &[(20, 10, false), (21, 11, true)],
        );
        let later = set(vec![leftover, via]);
        let got = compose_through(&earlier(), &later, 1, &[0], &filter(2, 0.0));
        let want = instance(
            true,
            &[(0, 5), (1, 6), (2, 7)],
            &[(10, 20, false), (11, 21, true)],
        );
        assert_eq!(got, vec![want]);
    }

    #[test]
    fn copies_of_a_later_set_started_on_the_earlier_start_instance_map_directly() {
        // The later set starts on part of the earlier start instance (0, 1 / 10) and maps
        // it onto 8, 9 / 30 reversed; a map with too few vertices is left out.
        let start = instance(false, &[(0, 0), (1, 1)], &[(10, 10, false)]);
        let copy = instance(false, &[(0, 8), (1, 9)], &[(10, 30, true)]);
        let later = set(vec![start, copy]);
        let got = compose_through(&earlier(), &later, 0, &[1], &filter(2, 0.0));
        assert_eq!(
            got,
            vec![instance(false, &[(0, 8), (1, 9)], &[(10, 30, true)])]
        );
        assert!(compose_through(&earlier(), &later, 0, &[1], &filter(3, 0.0)).is_empty());
        // 2 vertices and 1 edge of the start instance's 3 and 2: a fragment below 0.7.
        assert_eq!(
            compose_through(&earlier(), &later, 0, &[1], &filter(2, 0.6)),
            got
        );
        assert!(compose_through(&earlier(), &later, 0, &[1], &filter(2, 0.7)).is_empty());
    }
}
