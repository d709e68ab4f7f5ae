//! NumPy arguments checked once at the boundary, and results made into NumPy arrays.
//!
//! An argument must be a float64 NumPy array of the expected shape: anything else is a
//! `ValueError` that names the argument, the shape expected and what came. A contiguous array is
//! read in place (no copy); a strided view is copied once.

use std::borrow::Cow;

use nalgebra::DMatrix;
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A float64 array argument, borrowed read-only for the call.
pub(crate) struct Arg<'py> {
    array: PyReadonlyArrayDyn<'py, f64>,
}

impl Arg<'_> {
    /// Its values in row-major order: in place when contiguous, else copied.
    pub(crate) fn values(&self) -> Cow<'_, [f64]> {
        match self.array.as_slice() {
            Ok(s) => Cow::Borrowed(s),
            Err(_) => Cow::Owned(self.array.as_array().iter().copied().collect()),
        }
    }

    /// The length of its first axis.
    pub(crate) fn rows(&self) -> usize {
        self.array.shape()[0]
    }
}

/// What the caller passed, for an error message: `float32 array of shape (3,)`, `list`.
fn described(x: &Bound<'_, PyAny>) -> String {
    match x.cast::<PyUntypedArray>() {
        Ok(a) => format!("a {} array of shape {}", a.dtype(), shape(a.shape())),
        Err(_) => match x.get_type().name() {
            Ok(name) => format!("a {name}"),
            Err(_) => "an object of unknown type".into(),
        },
    }
}

/// `(3,)`, `(10, 6)`.
fn shape(dims: &[usize]) -> String {
    match dims {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            dims.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `x`, the argument `name`, as a float64 array whose shape is `want` (`None`: any length on
/// that axis, for a batch's N).
pub(crate) fn array<'py>(
    x: &Bound<'py, PyAny>,
    name: &str,
    want: &[Option<usize>],
) -> PyResult<Arg<'py>> {
    let expected = || {
        let dims: Vec<String> = want
            .iter()
            .map(|d| d.map_or("N".into(), |n| n.to_string()))
            .collect();
        match dims.as_slice() {
            [n] => format!("({n},)"),
            _ => format!("({})", dims.join(", ")),
        }
    };
    let wrong = || {
        PyValueError::new_err(format!(
            "argument `{name}`: expected a float64 NumPy array of shape {}, got {}",
            expected(),
            described(x)
        ))
    };
    let array = x.cast::<PyArrayDyn<f64>>().map_err(|_| wrong())?;
    let fits = array.ndim() == want.len()
        && array
            .shape()
            .iter()
            .zip(want)
            .all(|(got, want)| want.is_none_or(|w| *got == w));
    if !fits {
        return Err(wrong());
    }
    let array = array
        .try_readonly()
        .map_err(|e| PyValueError::new_err(format!("argument `{name}`: cannot be read: {e}")))?;
    Ok(Arg { array })
}

/// A vector of `n` values.
pub(crate) fn vector<'py>(x: &Bound<'py, PyAny>, name: &str, n: usize) -> PyResult<Arg<'py>> {
    array(x, name, &[Some(n)])
}

/// `m` as a C-ordered NumPy matrix.
pub(crate) fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    let out = PyArray2::zeros(py, [m.nrows(), m.ncols()], false);
    {
        let mut w = out.readwrite();
        let rows = w.as_slice_mut().expect("a new array is contiguous");
        for (k, x) in rows.iter_mut().enumerate() {
            *x = m[(k / m.ncols(), k % m.ncols())];
        }
    }
    out
}

/// A new C-ordered `rows x cols` array whose values `fill` writes (row-major), and a vector's
/// and a batch of matrices' twins.
pub(crate) fn filled<'py, E>(
    py: Python<'py>,
    dims: &[usize],
    fill: impl FnOnce(&mut [f64]) -> Result<(), E>,
) -> Result<Bound<'py, PyAny>, E> {
    let any = match *dims {
        [n] => PyArray1::<f64>::zeros(py, [n], false).into_any(),
        [r, c] => PyArray2::<f64>::zeros(py, [r, c], false).into_any(),
        [a, b, c] => PyArray3::<f64>::zeros(py, [a, b, c], false).into_any(),
        _ => unreachable!("arrays of one to three axes"),
    };
    {
        let array = any
            .cast::<PyArrayDyn<f64>>()
            .expect("a float64 array made here");
        let mut w = array.readwrite();
        fill(w.as_slice_mut().expect("a new array is contiguous"))?;
    }
    Ok(any)
}
