//! Vector and Matrix script results against nalgebra's, and the errors for
//! mismatched shapes and singular matrices.

use modpol::math::{Matrix, Vector};
use modpol::Runtime;

fn eval_vec(rt: &mut Runtime, src: &str) -> Vector {
    rt.eval(src)
        .unwrap_or_else(|e| panic!("{src}: {e}"))
        .cast::<Vector>()
}

fn eval_mat(rt: &mut Runtime, src: &str) -> Matrix {
    rt.eval(src)
        .unwrap_or_else(|e| panic!("{src}: {e}"))
        .cast::<Matrix>()
}

fn eval_f(rt: &mut Runtime, src: &str) -> f64 {
    rt.eval(src)
        .unwrap_or_else(|e| panic!("{src}: {e}"))
        .as_float()
        .unwrap()
}

fn err(rt: &mut Runtime, src: &str) -> String {
    rt.eval(src).unwrap_err().message
}

#[test]
fn arithmetic_matches_nalgebra() {
    let mut rt = Runtime::new();
    let a = Matrix::from_row_slice(3, 3, &[2.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 4.0]);
    let b = Matrix::from_row_slice(3, 2, &[1.0, -1.0, 0.0, 2.0, 3.0, 1.0]);
    let v = Vector::from_vec(vec![1.0, -2.0, 0.5]);
    let _ = rt.eval("let A = mat([[2, 1, 0.5], [1, 3, 0.2], [0.5, 0.2, 4]]); let B = mat([[1, -1], [0, 2], [3, 1]]); let v = vec([1, -2, 0.5]);").unwrap();
    assert_eq!(eval_mat(&mut rt, "A * B"), &a * &b);
    assert_eq!(eval_vec(&mut rt, "A * v"), &a * &v);
    assert_eq!(eval_vec(&mut rt, "A * [1, -2, 0.5]"), &a * &v);
    assert_eq!(eval_mat(&mut rt, "A + A - A * 2"), &a + &a - &a * 2.0);
    assert_eq!(
        eval_vec(&mut rt, "-v + [1, 1, 1]"),
        -&v + Vector::from_element(3, 1.0)
    );
    assert_eq!(eval_vec(&mut rt, "2 * v / 4"), &v * 2.0 / 4.0);
    assert_eq!(eval_mat(&mut rt, "B.t()"), b.transpose());
    let inv = eval_mat(&mut rt, "A.inv()");
    assert!((inv - a.clone().try_inverse().unwrap()).amax() < 1e-12);
    assert!((eval_f(&mut rt, "A.det()") - a.determinant()).abs() < 1e-12);
    assert_eq!(eval_f(&mut rt, "v.dot([1, 1, 1])"), v.sum());
    assert_eq!(eval_f(&mut rt, "v.norm()"), v.norm());
    assert_eq!(eval_f(&mut rt, "A.get(1, 2)"), 0.2);
    assert_eq!(eval_vec(&mut rt, "A.row(1)"), a.row(1).transpose());
    assert_eq!(eval_vec(&mut rt, "A.col(2)"), a.column(2).into_owned());
    assert_eq!(eval_f(&mut rt, "v[1]"), -2.0);
    assert_eq!(
        eval_vec(&mut rt, "let w = v; w[0] = 7; w"),
        Vector::from_vec(vec![7.0, -2.0, 0.5])
    );
    let x = eval_vec(&mut rt, "A.solve(v)");
    assert!((&a * x - &v).amax() < 1e-12);
    assert_eq!(
        rt.eval("v.len() + A.rows() + B.cols()")
            .unwrap()
            .as_int()
            .unwrap(),
        8
    );
    assert_eq!(
        eval_mat(&mut rt, "eye(2) + zeros(2, 2)"),
        Matrix::identity(2, 2)
    );
    assert_eq!(
        eval_vec(&mut rt, "ones(2) + zeros(2)"),
        Vector::from_element(2, 1.0)
    );
    assert_eq!(eval_vec(&mut rt, "linspace(0, 1, 5)")[3], 0.75);
    assert_eq!(
        rt.eval("v.to_array()").unwrap().into_array().unwrap().len(),
        3
    );
    assert_eq!(
        rt.eval("to_string(vec([1, 2.5]))")
            .unwrap()
            .into_string()
            .unwrap(),
        "[1.0, 2.5]"
    );
}

#[test]
fn shape_errors_and_singular_inverse() {
    let mut rt = Runtime::new();
    let m = err(&mut rt, "vec([1, 2]) + vec([1, 2, 3])");
    assert!(m.contains("length 2 and a Vector of length 3"), "{m}");
    let m = err(&mut rt, "mat([[1, 2], [3, 4]]) * mat([[1, 2, 3]])");
    assert!(m.contains("2x2 Matrix by a 1x3 Matrix"), "{m}");
    let m = err(&mut rt, "mat([[1, 2], [3, 4]]) * vec([1, 2, 3])");
    assert!(m.contains("2x2 Matrix by a Vector of length 3"), "{m}");
    let m = err(&mut rt, "mat([[1, 2], [2, 4]]).inv()");
    assert!(m.contains("singular"), "{m}");
    let m = err(&mut rt, "mat([[1, 2, 3]]).det()");
    assert!(m.contains("square"), "{m}");
    let m = err(&mut rt, "mat([[1, 2], [3]])");
    assert!(m.contains("rows of equal length"), "{m}");
    let m = err(&mut rt, "vec([1, \"a\"])");
    assert!(m.contains("vec[1] must be a number"), "{m}");
    let m = err(&mut rt, "vec([1, 2])[5]");
    assert!(m.contains("out of range"), "{m}");
    for (f, word) in [
        ("mean", "undefined"),
        ("max", "no maximum"),
        ("min", "no minimum"),
    ] {
        let m = err(&mut rt, &format!("zeros(0).{f}()"));
        assert!(m.contains("empty Vector") && m.contains(word), "{m}");
    }
    assert_eq!(
        eval_f(&mut rt, "vec([1, 5, 2]).max() + vec([1, 5, 2]).min()"),
        6.0
    );
    assert_eq!(eval_f(&mut rt, "vec([1, 5, 3]).mean()"), 3.0);
    let m = err(&mut rt, "vec([1, 2]).dot([1])");
    assert!(m.contains("length 2 and a Vector of length 1"), "{m}");
}
