//! `Vector` and `Matrix` script values (nalgebra): constructors, arithmetic with
//! shape checks, indexing, transpose, inverse, determinant, dot, norm, and
//! readable printing. Every function that takes a vector or matrix also takes
//! a Rhai array (of arrays); integers are accepted wherever floats are.

use super::core::{count, err, guard, matrix, num, to_array, vector, RResult, Registrar};
use crate::math::{Matrix, Vector};
use crate::memory;
use rhai::{Array, Dynamic, INT};

fn shape(m: &Matrix) -> String {
    format!("{}x{}", m.nrows(), m.ncols())
}

fn same_len(op: &str, a: &Vector, b: &Vector) -> RResult<()> {
    if a.len() != b.len() {
        return Err(err(format!(
            "cannot {op} a Vector of length {} and a Vector of length {}",
            a.len(),
            b.len()
        )));
    }
    Ok(())
}

fn same_shape(op: &str, a: &Matrix, b: &Matrix) -> RResult<()> {
    if a.shape() != b.shape() {
        return Err(err(format!(
            "cannot {op} a {} Matrix and a {} Matrix",
            shape(a),
            shape(b)
        )));
    }
    Ok(())
}

/// `v` itself, or the error `msg` when it has no elements (mean, max, min).
fn nonempty<'a>(v: &'a Vector, msg: &str) -> RResult<&'a Vector> {
    if v.is_empty() {
        Err(err(msg))
    } else {
        Ok(v)
    }
}

fn index(i: INT, len: usize, what: &str) -> RResult<usize> {
    if i < 0 || i as usize >= len {
        return Err(err(format!(
            "{what} index {i} is out of range for length {len} (indices run from 0 to {})",
            len as i64 - 1
        )));
    }
    Ok(i as usize)
}

fn fmt_num(x: f64) -> String {
    if x == x.trunc() && x.abs() < 1e15 {
        format!("{x:.1}")
    } else if x.abs() >= 1e-4 && x.abs() < 1e6 {
        let s = format!("{x:.6}");
        let s = s.trim_end_matches('0');
        // 1.9999999 rounds to "2.000000": keep one zero after the point.
        if s.ends_with('.') {
            format!("{s}0")
        } else {
            s.to_string()
        }
    } else {
        format!("{x:.4e}")
    }
}

/// The printed form of a vector: `[1.0, 2.5, -3.0]`.
pub fn format_vector(v: &Vector) -> String {
    let items: Vec<String> = v.iter().map(|&x| fmt_num(x)).collect();
    format!("[{}]", items.join(", "))
}

/// The printed form of a matrix, one row per line, columns aligned.
pub fn format_matrix(m: &Matrix) -> String {
    if m.nrows() == 0 || m.ncols() == 0 {
        return format!("Matrix {}x{} []", m.nrows(), m.ncols());
    }
    let cells: Vec<Vec<String>> = (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| fmt_num(m[(i, j)])).collect())
        .collect();
    let width = cells.iter().flatten().map(|c| c.len()).max().unwrap_or(1);
    let rows: Vec<String> = cells
        .iter()
        .map(|r| {
            let items: Vec<String> = r.iter().map(|c| format!("{c:>width$}")).collect();
            format!("[{}]", items.join(", "))
        })
        .collect();
    format!(
        "Matrix {}x{}\n[{}]",
        m.nrows(),
        m.ncols(),
        rows.join(",\n ")
    )
}

fn inverse(m: &Matrix) -> RResult<Matrix> {
    if !m.is_square() {
        return Err(err(format!(
            "only a square Matrix has an inverse, got {}",
            shape(m)
        )));
    }
    if m.nrows() == 0 {
        return Ok(m.clone());
    }
    // The SVD below iterates until the singular values converge, which NaN
    // or ∞ never do (it hung for 3 × 3 and larger, and panicked for 2 × 2).
    if let Some(k) = m.iter().position(|x| !x.is_finite()) {
        let (i, j) = (k % m.nrows(), k / m.nrows());
        return Err(err(format!(
            "the {} Matrix has a non-finite entry {} at ({i}, {j}); it has no inverse",
            shape(m),
            m[(i, j)]
        )));
    }
    // Refuse numerically singular matrices rather than return huge garbage:
    // the reciprocal condition number from the singular values.
    let sv = m.clone().svd(false, false).singular_values;
    let (smax, smin) = (sv.max(), sv.min());
    if smin.is_nan() || smin <= 0.0 || smin / smax < 1e-14 {
        return Err(err(format!(
            "the {} Matrix is singular (condition number {:.2e}); it has no inverse",
            shape(m),
            if smin > 0.0 {
                smax / smin
            } else {
                f64::INFINITY
            }
        )));
    }
    m.clone().try_inverse().ok_or_else(|| {
        err(format!(
            "the {} Matrix is singular; it has no inverse",
            shape(m)
        ))
    })
}

/// Register Vector and Matrix.
pub fn register(r: &mut Registrar) {
    r.domain("linear algebra");
    r.ty::<Vector>("Vector")
        .ty::<Matrix>("Matrix")
        .saveable::<Vector>("Vector")
        .saveable::<Matrix>("Matrix");

    r.func(
        "vec",
        "vec(array) -> Vector",
        "a Vector from an array of numbers",
        |a: Dynamic| -> RResult<Vector> { guard(|| vector(&a, "vec")) },
    );
    r.func(
        "mat",
        "mat(rows) -> Matrix",
        "a Matrix from an array of rows",
        |a: Dynamic| -> RResult<Matrix> { guard(|| matrix(&a, "mat")) },
    );
    r.func(
        "zeros",
        "zeros(n) -> Vector",
        "a Vector of n zeros",
        |n: Dynamic| -> RResult<Vector> {
            guard(|| {
                let n = count(&n, "zeros")?;
                Ok(Vector::from_vec(memory::filled("zeros(n)", n, 0.0)?))
            })
        },
    );
    r.func(
        "zeros",
        "zeros(rows, cols) -> Matrix",
        "a Matrix of zeros",
        |a: Dynamic, b: Dynamic| -> RResult<Matrix> {
            guard(|| {
                let (r, c) = (count(&a, "zeros rows")?, count(&b, "zeros cols")?);
                Ok(memory::matrix("zeros(rows, cols)", r, c, 0.0)?)
            })
        },
    );
    r.func(
        "ones",
        "ones(n) -> Vector",
        "a Vector of n ones",
        |n: Dynamic| -> RResult<Vector> {
            guard(|| {
                let n = count(&n, "ones")?;
                Ok(Vector::from_vec(memory::filled("ones(n)", n, 1.0)?))
            })
        },
    );
    r.func(
        "eye",
        "eye(n) -> Matrix",
        "the n x n identity Matrix",
        |n: Dynamic| -> RResult<Matrix> {
            guard(|| {
                let n = count(&n, "eye")?;
                let mut m = memory::matrix("eye(n)", n, n, 0.0)?;
                m.fill_diagonal(1.0);
                Ok(m)
            })
        },
    );
    r.func(
        "diag",
        "diag(v) -> Matrix",
        "a diagonal Matrix with v on the diagonal",
        |v: Dynamic| -> RResult<Matrix> {
            guard(|| {
                let v = vector(&v, "diag")?;
                let n = v.len();
                let mut m = memory::matrix("diag(v)", n, n, 0.0)?;
                m.set_diagonal(&v);
                Ok(m)
            })
        },
    );
    r.func(
        "linspace",
        "linspace(a, b, n) -> Vector",
        "n evenly spaced numbers from a to b",
        |a: Dynamic, b: Dynamic, n: Dynamic| -> RResult<Vector> {
            guard(|| {
                let (a, b, n) = (
                    num(&a, "linspace start")?,
                    num(&b, "linspace end")?,
                    count(&n, "linspace count")?,
                );
                memory::check("linspace(a, b, n)", &[n], 8)?;
                Ok(match n {
                    0 => Vector::zeros(0),
                    1 => Vector::from_element(1, a),
                    _ => Vector::from_fn(n, |i, _| a + (b - a) * i as f64 / (n - 1) as f64),
                })
            })
        },
    );

    // Arithmetic. Vector ± Vector/array, Matrix ± Matrix, products, scalars.
    // One doc entry per operator (below), an overload per operand types.
    r.overload("+", |a: Vector, b: Vector| -> RResult<Vector> {
        same_len("add", &a, &b)?;
        Ok(a + b)
    });
    r.overload("-", |a: Vector, b: Vector| -> RResult<Vector> {
        same_len("subtract", &a, &b)?;
        Ok(a - b)
    });
    r.overload("+", |a: Vector, b: Array| -> RResult<Vector> {
        let b = vector(&Dynamic::from(b), "right operand")?;
        same_len("add", &a, &b)?;
        Ok(a + b)
    });
    r.overload("-", |a: Vector, b: Array| -> RResult<Vector> {
        let b = vector(&Dynamic::from(b), "right operand")?;
        same_len("subtract", &a, &b)?;
        Ok(a - b)
    });
    r.overload("+", |a: Array, b: Vector| -> RResult<Vector> {
        let a = vector(&Dynamic::from(a), "left operand")?;
        same_len("add", &a, &b)?;
        Ok(a + b)
    });
    r.overload("-", |a: Array, b: Vector| -> RResult<Vector> {
        let a = vector(&Dynamic::from(a), "left operand")?;
        same_len("subtract", &a, &b)?;
        Ok(a - b)
    });
    r.overload("+", |a: Matrix, b: Matrix| -> RResult<Matrix> {
        same_shape("add", &a, &b)?;
        Ok(a + b)
    });
    r.overload("-", |a: Matrix, b: Matrix| -> RResult<Matrix> {
        same_shape("subtract", &a, &b)?;
        Ok(a - b)
    });
    r.overload("-", |a: Vector| -a);
    r.overload("-", |a: Matrix| -a);
    r.overload("*", |a: Matrix, b: Matrix| -> RResult<Matrix> {
        if a.ncols() != b.nrows() {
            return Err(err(format!(
                "cannot multiply a {} Matrix by a {} Matrix: inner dimensions differ",
                shape(&a),
                shape(&b)
            )));
        }
        Ok(a * b)
    });
    r.overload("*", |a: Matrix, b: Vector| -> RResult<Vector> {
        if a.ncols() != b.len() {
            return Err(err(format!(
                "cannot multiply a {} Matrix by a Vector of length {}",
                shape(&a),
                b.len()
            )));
        }
        Ok(a * b)
    });
    r.overload("*", |a: Matrix, b: Array| -> RResult<Vector> {
        let b = vector(&Dynamic::from(b), "right operand")?;
        if a.ncols() != b.len() {
            return Err(err(format!(
                "cannot multiply a {} Matrix by a Vector of length {}",
                shape(&a),
                b.len()
            )));
        }
        Ok(a * b)
    });
    r.overload("*", |a: Vector, s: f64| a * s);
    r.overload("*", |s: f64, a: Vector| a * s);
    r.overload("*", |a: Vector, s: INT| a * s as f64);
    r.overload("*", |s: INT, a: Vector| a * s as f64);
    r.overload("*", |a: Matrix, s: f64| a * s);
    r.overload("*", |s: f64, a: Matrix| a * s);
    r.overload("*", |a: Matrix, s: INT| a * s as f64);
    r.overload("*", |s: INT, a: Matrix| a * s as f64);
    r.overload("/", |a: Vector, s: f64| a / s);
    r.overload("/", |a: Vector, s: INT| a / s as f64);
    r.overload("/", |a: Matrix, s: f64| a / s);
    r.overload("/", |a: Matrix, s: INT| a / s as f64);
    r.overload("==", |a: Vector, b: Vector| a == b);
    r.overload("!=", |a: Vector, b: Vector| a != b);
    r.overload("==", |a: Matrix, b: Matrix| a == b);
    r.overload("!=", |a: Matrix, b: Matrix| a != b);
    r.doc(
        "+ -",
        "a + b, a - b",
        "element-wise sum/difference of equal-shaped Vectors (or arrays) or Matrices; -a negates",
    )
    .doc(
        "*",
        "M * N, M * v, s * v, v * s",
        "matrix product, matrix-vector product, scaling by a number",
    )
    .doc("/", "v / s, M / s", "division by a number")
    .doc(
        "== !=",
        "v == w, M != N",
        "exact equality of two Vectors or two Matrices (same shape, every element equal)",
    );

    // Indexing.
    r.indexer(
        "v[i], v[i] = x",
        "read or write element i of a Vector (0-based)",
        |v: &mut Vector, i: INT| -> RResult<f64> { Ok(v[index(i, v.len(), "Vector")?]) },
        |v: &mut Vector, i: INT, x: Dynamic| -> RResult<()> {
            let k = index(i, v.len(), "Vector")?;
            v[k] = num(&x, "a Vector element")?;
            Ok(())
        },
    );
    r.func(
        "get",
        "m.get(i, j) -> float",
        "element (i, j) of a Matrix (0-based)",
        |m: &mut Matrix, i: INT, j: INT| -> RResult<f64> {
            Ok(m[(index(i, m.nrows(), "row")?, index(j, m.ncols(), "column")?)])
        },
    );
    r.func(
        "set",
        "m.set(i, j, x)",
        "set element (i, j) of a Matrix",
        |m: &mut Matrix, i: INT, j: INT, x: Dynamic| -> RResult<()> {
            let (i, j) = (index(i, m.nrows(), "row")?, index(j, m.ncols(), "column")?);
            m[(i, j)] = num(&x, "a Matrix element")?;
            Ok(())
        },
    );
    r.func(
        "row",
        "m.row(i) -> Vector",
        "row i of a Matrix as a Vector",
        |m: &mut Matrix, i: INT| -> RResult<Vector> {
            Ok(m.row(index(i, m.nrows(), "row")?).transpose())
        },
    );
    r.func(
        "col",
        "m.col(j) -> Vector",
        "column j of a Matrix as a Vector",
        |m: &mut Matrix, j: INT| -> RResult<Vector> {
            Ok(m.column(index(j, m.ncols(), "column")?).into_owned())
        },
    );

    // Properties and algebra.
    r.func(
        "len",
        "v.len() -> int",
        "number of elements",
        |v: &mut Vector| v.len() as INT,
    );
    r.func(
        "rows",
        "m.rows() -> int",
        "number of rows",
        |m: &mut Matrix| m.nrows() as INT,
    );
    r.func(
        "cols",
        "m.cols() -> int",
        "number of columns",
        |m: &mut Matrix| m.ncols() as INT,
    );
    r.func("t", "m.t() -> Matrix", "transpose", |m: &mut Matrix| {
        m.transpose()
    });
    r.func(
        "t",
        "v.t() -> Matrix",
        "a Vector as a 1 x n row Matrix",
        // A real Matrix: nalgebra's transpose is a row-vector type the
        // scripts know nothing of (it printed as a Rust type name, and neither
        // arithmetic nor save took it).
        |v: &mut Vector| Matrix::from_row_slice(1, v.len(), v.as_slice()),
    );
    r.func(
        "inv",
        "m.inv() -> Matrix",
        "inverse of a square, non-singular Matrix",
        |m: &mut Matrix| -> RResult<Matrix> { guard(|| inverse(m)) },
    );
    r.func(
        "det",
        "m.det() -> float",
        "determinant of a square Matrix",
        |m: &mut Matrix| -> RResult<f64> {
            if !m.is_square() {
                return Err(err(format!(
                    "only a square Matrix has a determinant, got {}",
                    shape(m)
                )));
            }
            Ok(m.determinant())
        },
    );
    r.func(
        "trace",
        "m.trace() -> float",
        "sum of the diagonal of a square Matrix",
        |m: &mut Matrix| -> RResult<f64> {
            if !m.is_square() {
                return Err(err(format!(
                    "only a square Matrix has a trace, got {}",
                    shape(m)
                )));
            }
            Ok(m.trace())
        },
    );
    r.func(
        "solve",
        "m.solve(b) -> Vector",
        "the x with m x = b (LU with partial pivoting)",
        |m: &mut Matrix, b: Dynamic| -> RResult<Vector> {
            guard(|| {
                let b = vector(&b, "solve right-hand side")?;
                if !m.is_square() || m.nrows() != b.len() {
                    return Err(err(format!(
                        "solve needs a square Matrix and a matching Vector, got {} and length {}",
                        shape(m),
                        b.len()
                    )));
                }
                if !b.iter().all(|x| x.is_finite()) {
                    return Err(err(
                        "solve: the right-hand side has a NaN or infinite entry",
                    ));
                }
                inverse(m)?; // the same singularity and finiteness checks as inv()
                if m.nrows() == 0 {
                    return Ok(Vector::zeros(0));
                }
                m.clone()
                    .lu()
                    .solve(&b)
                    .ok_or_else(|| err("the Matrix is singular; the system has no unique solution"))
            })
        },
    );
    r.func(
        "dot",
        "v.dot(w) -> float",
        "inner product of two Vectors of equal length",
        |v: &mut Vector, w: Dynamic| -> RResult<f64> {
            guard(|| {
                let w = vector(&w, "dot argument")?;
                same_len("take the dot product of", v, &w)?;
                Ok(v.dot(&w))
            })
        },
    );
    r.func(
        "norm",
        "v.norm() -> float",
        "Euclidean norm",
        |v: &mut Vector| v.norm(),
    );
    r.func(
        "norm",
        "m.norm() -> float",
        "Frobenius norm",
        |m: &mut Matrix| m.norm(),
    );
    r.func(
        "sum",
        "v.sum() -> float",
        "sum of the elements",
        |v: &mut Vector| v.sum(),
    );
    r.func(
        "mean",
        "v.mean() -> float",
        "mean of the elements",
        |v: &mut Vector| -> RResult<f64> {
            Ok(nonempty(v, "the mean of an empty Vector is undefined")?.mean())
        },
    );
    r.func(
        "max",
        "v.max() -> float",
        "largest element",
        |v: &mut Vector| -> RResult<f64> {
            Ok(nonempty(v, "an empty Vector has no maximum")?.max())
        },
    );
    r.func(
        "min",
        "v.min() -> float",
        "smallest element",
        |v: &mut Vector| -> RResult<f64> {
            Ok(nonempty(v, "an empty Vector has no minimum")?.min())
        },
    );
    r.func(
        "to_array",
        "v.to_array() -> array",
        "the elements as an array of floats",
        |v: &mut Vector| -> Array { to_array(v) },
    );
    r.func(
        "to_array",
        "m.to_array() -> array",
        "the rows as an array of arrays",
        |m: &mut Matrix| -> Array {
            (0..m.nrows())
                .map(|i| Dynamic::from_array(to_array(&m.row(i).transpose())))
                .collect()
        },
    );
    r.display::<Vector>(
        "v",
        "a Vector prints as [1.0, 2.5]; debug output as Vector[1.0, 2.5]",
        |v| format_vector(v),
        |v| format!("Vector{}", format_vector(v)),
    );
    r.display::<Matrix>(
        "m",
        "a Matrix prints its shape and its rows, columns aligned",
        |m| format_matrix(m),
        |m| format_matrix(m),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printing() {
        assert_eq!(
            format_vector(&Vector::from_vec(vec![1.0, 2.5, -3.0])),
            "[1.0, 2.5, -3.0]"
        );
        let m = Matrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 40.0]);
        assert_eq!(
            format_matrix(&m),
            "Matrix 2x2\n[[ 1.0,  2.0],\n [ 3.0, 40.0]]"
        );
    }

    #[test]
    fn singular_inverse_is_refused() {
        let m = Matrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        assert!(inverse(&m).is_err());
        let ok = Matrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 3.0]);
        assert!((inverse(&ok).unwrap() * ok - Matrix::identity(2, 2)).amax() < 1e-12);
    }
}
