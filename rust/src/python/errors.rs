//! The core's errors as Python exceptions, in one place: each error enum
//! mapped by variant (never by comparing messages), every variant named so
//! that a new one must be given its exception here.

use crate::envmap;
use crate::kernels::transform::MatrixError;
use crate::mesh::MeshError;
use crate::raster::RenderError;
use crate::refine::RefineError;
use pyo3::exceptions::{PyIndexError, PyMemoryError, PyValueError};
use pyo3::PyErr;

/// A matrix argument `name` refused by the core.
pub(super) fn matrix_error(name: &str, e: MatrixError) -> PyErr {
    PyValueError::new_err(format!("{name} {e}"))
}

pub(super) fn render_error(e: RenderError) -> PyErr {
    match e {
        RenderError::IndexOutOfRange { .. } => PyIndexError::new_err(e.to_string()),
        RenderError::OutOfMemory { .. } => PyMemoryError::new_err(e.to_string()),
        RenderError::Length { .. }
        | RenderError::Size(_)
        | RenderError::Texture(_)
        | RenderError::Matrix { .. }
        | RenderError::Material(_) => PyValueError::new_err(e.to_string()),
        // Only after the cancel flag was set, and then the exception that
        // set it (KeyboardInterrupt) is raised instead (`detach`).
        RenderError::Cancelled => PyValueError::new_err(e.to_string()),
    }
}

pub(super) fn refine_error(e: RefineError) -> PyErr {
    match e {
        RefineError::Mesh(e) => mesh_error(e),
        RefineError::Level(_) | RefineError::TooLarge(_) => PyValueError::new_err(e.to_string()),
        RefineError::OutOfMemory(_) => PyMemoryError::new_err(e.to_string()),
        // As `RenderError::Cancelled`: the interrupt's own exception wins.
        RefineError::Cancelled => PyValueError::new_err(e.to_string()),
    }
}

pub(super) fn mesh_error(e: MeshError) -> PyErr {
    match e {
        MeshError::IndexOutOfRange { .. } => PyIndexError::new_err(e.to_string()),
        MeshError::Length { .. } => PyValueError::new_err(e.to_string()),
    }
}

pub(super) fn envmap_error(e: envmap::Error) -> PyErr {
    match e {
        envmap::Error::Invalid(s) => PyValueError::new_err(s),
        envmap::Error::OutOfMemory => PyMemoryError::new_err(e.to_string()),
        // As `RenderError::Cancelled`: the interrupt's own exception wins.
        envmap::Error::Cancelled => PyValueError::new_err(e.to_string()),
    }
}
