//! Script values to numbers, vectors and matrices and back: integers work
//! wherever floats do, arrays wherever vectors do, arrays of rows wherever
//! matrices do.

use super::{err, RResult};
use crate::math::{Matrix, Vector};
use rhai::{Array, Dynamic, Variant};

/// A number from an integer or a float.
pub fn num(d: &Dynamic, what: &str) -> RResult<f64> {
    if let Ok(x) = d.as_float() {
        Ok(x)
    } else if let Ok(i) = d.as_int() {
        Ok(i as f64)
    } else {
        Err(err(format!(
            "{what} must be a number, got {}",
            type_name(d)
        )))
    }
}

/// An integer (a float with no fractional part is accepted too).
pub fn int(d: &Dynamic, what: &str) -> RResult<i64> {
    if let Ok(i) = d.as_int() {
        Ok(i)
    } else if let Ok(x) = d.as_float() {
        // Beyond 2^53 a float no longer holds every whole number (and `as`
        // would saturate 1e308 to i64::MAX without a word).
        if x.fract() == 0.0 && x.abs() <= 9_007_199_254_740_992.0 {
            Ok(x as i64)
        } else if x.fract() == 0.0 && x.is_finite() {
            Err(err(format!(
                "{what} must be a whole number of at most 2^53 in size, got {x:e}"
            )))
        } else {
            Err(err(format!("{what} must be a whole number, got {x}")))
        }
    } else {
        Err(err(format!(
            "{what} must be a whole number, got {}",
            type_name(d)
        )))
    }
}

/// A non-negative count.
pub fn count(d: &Dynamic, what: &str) -> RResult<usize> {
    let i = int(d, what)?;
    usize::try_from(i).map_err(|_| err(format!("{what} must not be negative, got {i}")))
}

/// [`vector`] for an argument the callee owns: a Vector is moved out, not
/// copied.
pub fn vector_owned(d: Dynamic, what: &str) -> RResult<Vector> {
    if d.is::<Vector>() {
        return Ok(d.cast::<Vector>());
    }
    vector(&d, what)
}

/// A vector from a `Vector` or an array of numbers.
pub fn vector(d: &Dynamic, what: &str) -> RResult<Vector> {
    // Borrow rather than clone the Dynamic: one copy of the data, not two.
    if let Some(v) = d.read_lock::<Vector>() {
        return Ok(v.clone());
    }
    if let Some(a) = d.clone().try_cast::<Array>() {
        let xs = a
            .iter()
            .enumerate()
            .map(|(i, x)| num(x, &format!("{what}[{i}]")))
            .collect::<RResult<Vec<f64>>>()?;
        return Ok(Vector::from_vec(xs));
    }
    if let Some(m) = d.clone().try_cast::<Matrix>() {
        if m.ncols() == 1 {
            return Ok(m.column(0).into_owned());
        }
    }
    if d.is::<f64>() || d.is::<i64>() {
        return Ok(Vector::from_element(1, num(d, what)?));
    }
    Err(err(format!(
        "{what} must be a Vector or an array of numbers, got {}",
        type_name(d)
    )))
}

/// A matrix from a `Matrix` or an array of rows (arrays or Vectors).
pub fn matrix(d: &Dynamic, what: &str) -> RResult<Matrix> {
    if let Some(m) = d.clone().try_cast::<Matrix>() {
        return Ok(m);
    }
    if let Some(rows) = d.clone().try_cast::<Array>() {
        if rows.is_empty() {
            return Ok(Matrix::zeros(0, 0));
        }
        let rows = rows
            .iter()
            .enumerate()
            .map(|(i, r)| vector(r, &format!("{what} row {i}")))
            .collect::<RResult<Vec<Vector>>>()?;
        let cols = rows[0].len();
        if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != cols) {
            return Err(err(format!(
                "{what} must have rows of equal length: row 0 has {cols}, row {i} has {}",
                r.len()
            )));
        }
        return Ok(Matrix::from_fn(rows.len(), cols, |i, j| rows[i][j]));
    }
    Err(err(format!(
        "{what} must be a Matrix or an array of rows, got {}",
        type_name(d)
    )))
}

/// A matrix, or a number `x` meaning `x·I` of size `n`.
pub fn matrix_or_scalar(d: &Dynamic, n: usize, what: &str) -> RResult<Matrix> {
    if d.is::<f64>() || d.is::<i64>() {
        Ok(Matrix::identity(n, n) * num(d, what)?)
    } else {
        matrix(d, what)
    }
}

/// Every element of an array cast to `T` (e.g. an array of trajectories).
pub fn array_of<T: Variant + Clone>(d: &Dynamic, what: &str, elem: &str) -> RResult<Vec<T>> {
    let a = d.clone().try_cast::<Array>().ok_or_else(|| {
        err(format!(
            "{what} must be an array of {elem}, got {}",
            type_name(d)
        ))
    })?;
    a.into_iter()
        .enumerate()
        .map(|(i, x)| {
            let tn = type_name(&x);
            x.try_cast::<T>()
                .ok_or_else(|| err(format!("{what}[{i}] must be a {elem}, got {tn}")))
        })
        .collect()
}

/// A vector as a Rhai array of floats.
pub fn to_array(v: &Vector) -> Array {
    v.iter().map(|&x| Dynamic::from_float(x)).collect()
}

/// A user-facing type name ("Vector" rather than nalgebra's generic name).
pub fn type_name(d: &Dynamic) -> String {
    let n = d.type_name();
    // nalgebra's names carry full paths and generic arguments
    // (`nalgebra::base::matrix::Matrix<f64, nalgebra::base::dimension::Dyn, ...>`).
    // A column vector has Dyn rows and one (Const<1>) column.
    if n.starts_with("nalgebra::") && n.contains("Dyn, nalgebra::base::dimension::Const<1>") {
        "Vector".into()
    } else if n.starts_with("nalgebra::") {
        "Matrix".into()
    } else if n.contains("::") {
        n.rsplit("::").next().unwrap_or(n).into()
    } else {
        n.into()
    }
}
