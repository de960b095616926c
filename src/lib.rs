//! # gisd — generalized intrinsic symmetry detection
//!
//! Finds the parts of one 3D surface that repeat — rigidly, mirrored, bent
//! near-isometrically, or deformed in general — following Berner, Wand, Mitra, Schilling
//! and Seidel, *Generalized Intrinsic Symmetry Detection*.
//!
//! The pipeline (see [`pipeline::Analysis`]): [`surface`] (sampling, topology graph) →
//! [`curvature`] (MLS) → feature graph → graph matching → dense symmetries. Every stage is a
//! plain function from its input type to its output type with an options struct; the C ABI
//! lives in `ffi` and holds no algorithm.
//!
//! Units and conventions: lengths are in the caller's model units unless a field says "in
//! units of ε" (the analysis scale); normals point outward (counter-clockwise triangles);
//! a sphere of radius R has principal curvatures +1/R.

pub mod curvature;
pub mod deform;
pub mod error;
pub mod evaluation;
pub mod features;
pub mod ffi;
pub mod io;
pub mod matching;
pub mod output;
pub mod params;
pub mod pipeline;
pub mod progress;
pub mod scenes;
pub mod spatial;
pub mod surface;

pub use error::{Error, Result};
pub use params::{Params, Preset};
pub use pipeline::Analysis;
pub use progress::Stage;
