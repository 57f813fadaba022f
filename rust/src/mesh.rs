//! The triangle mesh, below both the rasterizer ([`crate::raster`]) and
//! curved refinement ([`crate::refine`]): the borrowed arrays, the limit on
//! their size and the errors a mesh can have, so that refinement depends on
//! no part of the rasterizer.

/// A triangle mesh: float32 xyz triples and triangles of vertex indices.
#[derive(Clone, Copy, Debug)]
pub struct Mesh<'a> {
    pub positions: &'a [f32],
    pub normals: &'a [f32],
    /// Three indices per triangle; each must be in `0..vertex count`.
    pub triangles: &'a [i64],
}

/// Largest number of triangles: the rasterizer's triangle ids carry a tag
/// bit (`raster::tiles::CLIPPED`), so fewer than 2^31.
pub const MAX_TRIANGLES: usize = (1 << 31) - 1;

/// What is wrong with a mesh.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MeshError {
    /// `triangles[triangle]` holds an index outside `0..vertices`.
    IndexOutOfRange { triangle: usize, index: i64, vertices: usize },
    /// An array has the wrong number of elements.
    Length { what: &'static str, got: usize, expected: usize },
}

impl core::fmt::Display for MeshError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MeshError::IndexOutOfRange { triangle, index, vertices: 0 } => {
                write!(f, "triangle {triangle} has vertex index {index}, but there are no vertices")
            }
            MeshError::IndexOutOfRange { triangle, index, vertices } => {
                write!(f, "triangle {triangle} has vertex index {index}, outside 0..{}", vertices - 1)
            }
            MeshError::Length { what, got, expected } => write!(f, "{what} has {got} elements, expected {expected}"),
        }
    }
}

impl std::error::Error for MeshError {}
