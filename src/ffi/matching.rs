//! `gisd_match_edge`: the discrete symmetries (graph-matching instance sets) as returned
//! by the analysis accessors.

use crate::matching::{DiscreteInstance, DiscreteSymmetries};

/// An edge correspondence of a matched instance.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct gisd_match_edge {
    /// The start instance's feature edge (index into `gisd_analysis_feature_edges`).
    pub start_edge: u32,
    /// This instance's feature edge it maps to.
    pub edge: u32,
    /// 1 when `edge` runs opposite to `start_edge` (its `from` end corresponds to the start
    /// edge's `to` end), else 0.
    pub reversed: u32,
}

/// The C copy of one instance: vertex pairs and edge correspondences.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct InstanceArrays {
    pub mirrored: bool,
    /// (start-instance vertex, this instance's vertex) per correspondence.
    pub vertices: Vec<[u32; 2]>,
    pub edges: Vec<gisd_match_edge>,
}

/// The C copy of the discrete symmetries: per set its score and instances.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MatchArrays {
    pub sets: Vec<(f64, Vec<InstanceArrays>)>,
}

impl From<&DiscreteInstance> for InstanceArrays {
    fn from(i: &DiscreteInstance) -> Self {
        InstanceArrays {
            mirrored: i.mirrored,
            vertices: i.vertices.iter().map(|&(a, b)| [a, b]).collect(),
            edges: i
                .edges
                .iter()
                .map(|e| gisd_match_edge {
                    start_edge: e.start_edge,
                    edge: e.edge,
                    reversed: u32::from(e.reversed),
                })
                .collect(),
        }
    }
}

impl From<&DiscreteSymmetries> for MatchArrays {
    fn from(d: &DiscreteSymmetries) -> Self {
        MatchArrays {
            sets: d
                .sets
                .iter()
                .map(|s| {
                    (
                        s.score,
                        s.instances.iter().map(InstanceArrays::from).collect(),
                    )
                })
                .collect(),
        }
    }
}
