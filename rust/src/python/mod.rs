//! The Python bindings: the only module that knows about Python.
//!
//! It turns numpy arrays into slices, checks every length against every
//! other before any kernel runs, releases the GIL around the kernel, and
//! turns errors into Python exceptions. The Python package in front of it
//! (`python/spheremap`) has already converted dtypes and layouts, so these
//! functions take C-contiguous float32 or float64 arrays only and say so
//! when handed anything else.
//!
//! One topic per file; this one only registers what they define:
//!
//! * `args`: argument conversion (arrays to checked slices, names to enums,
//!   matrices, output views that share no byte with an input);
//! * `detach`: the GIL released around long calls, Ctrl-C polled, progress;
//! * `info`: module information (instruction sets, threads, stage clocks);
//! * `color`: the tone kernel and the sRGB transfer function;
//! * `kernels`, `render`, `refine`, `envmap`, `png`: the bindings of each part
//!   of the core.

use pyo3::prelude::*;

mod args;
mod color;
mod detach;
mod envmap;
mod errors;
mod info;
mod kernels;
mod png;
mod refine;
mod render;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(info::isa, m)?)?;
    m.add_function(wrap_pyfunction!(info::_profile_render, m)?)?;
    m.add_function(wrap_pyfunction!(info::_render_stages, m)?)?;
    m.add_function(wrap_pyfunction!(info::supported_isas, m)?)?;
    m.add_function(wrap_pyfunction!(info::set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(info::get_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::sphere_texcoords, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::sphere_texcoords_plain, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::rsqrt_into, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::normalize_into, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::reflect_into, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::fake_texcoords_into, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::normal_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::transform_points_into, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::transform_normals_into, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::sphere_directions_into, m)?)?;
    m.add_function(wrap_pyfunction!(render::render, m)?)?;
    m.add_class::<render::PyTexture>()?;
    m.add_class::<render::PyPreparedMesh>()?;
    m.add_class::<render::PyMaterial>()?;
    m.add_class::<render::PyRenderOptions>()?;
    m.add_function(wrap_pyfunction!(render::render_coverage, m)?)?;
    m.add_function(wrap_pyfunction!(refine::refine, m)?)?;
    m.add_function(wrap_pyfunction!(render::sample_envmap, m)?)?;
    m.add_function(wrap_pyfunction!(envmap::envmap_resample, m)?)?;
    m.add_function(wrap_pyfunction!(envmap::envmap_mip_levels, m)?)?;
    m.add_function(wrap_pyfunction!(envmap::envmap_read, m)?)?;
    m.add_function(wrap_pyfunction!(envmap::envmap_pixel_directions, m)?)?;
    m.add_function(wrap_pyfunction!(envmap::default_sky, m)?)?;
    m.add_function(wrap_pyfunction!(png::png_decode, m)?)?;
    m.add_function(wrap_pyfunction!(color::tonemap_into, m)?)?;
    m.add_function(wrap_pyfunction!(color::srgb_transfer_into, m)?)?;
    m.add("MAX_IMAGE_PIXELS", crate::pngio::MAX_PIXELS)?;
    m.add_function(wrap_pyfunction!(png::png_encode, m)?)?;
    info::add_names_and_limits(m)?;
    Ok(())
}
