//! The `gisd-symmetries/1` JSON document written by `gisd detect` and read back by the
//! evaluation metric (see DESIGN.md, "Output formats").

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Value of the `format` key.
pub const SYMMETRIES_FORMAT: &str = "gisd-symmetries/1";

/// The whole document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SymmetryReport {
    /// Always [`SYMMETRIES_FORMAT`].
    pub format: String,
    /// What was analysed.
    pub input: InputSummary,
    /// Detected symmetry sets, best first.
    pub symmetries: Vec<SymmetrySet>,
    /// Wall-clock time per stage in milliseconds, keyed by stage name.
    #[serde(default)]
    pub timings_ms: BTreeMap<String, f64>,
}

/// Size and kind of the analysed input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputSummary {
    /// Number of caller vertices (mesh vertices or points).
    pub vertices: usize,
    /// `"mesh"` or `"points"`.
    pub kind: String,
}

/// One symmetry set: instances of one urshape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SymmetrySet {
    /// Outer-loop score of the discrete match (`matching::SetScore`: by default the expected
    /// gain Σ(1 − exp(−λ nᵢ)), in [0, number of instances]).
    pub score: f64,
    /// The instances of the set.
    pub instances: Vec<Instance>,
}

/// One instance of a symmetry set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Instance {
    /// Indices into the caller's vertices, ascending.
    pub vertices: Vec<u32>,
    /// True when the instance is a mirror image of the urshape.
    pub mirrored: bool,
    /// RMS point-to-plane residual after alignment, in model units.
    pub residual: f64,
}

impl SymmetryReport {
    /// An empty report for an input of `vertices` caller vertices of the given kind.
    pub fn empty(vertices: usize, kind: &str) -> Self {
        SymmetryReport {
            format: SYMMETRIES_FORMAT.to_string(),
            input: InputSummary {
                vertices,
                kind: kind.to_string(),
            },
            symmetries: Vec::new(),
            timings_ms: BTreeMap::new(),
        }
    }
}
