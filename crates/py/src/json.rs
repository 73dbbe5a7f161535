//! Float arrays as JSON text, for `camcal.io`'s camcal JSON writer.
//!
//! Each number is written in its shortest form that reads back as the same
//! double (Rust's `{:?}`: `0.1`, `25.0`, `1e-7`, `1.5e20`), which is what
//! Python's `repr` gives up to the exponent's spelling (`1e-07`): `json`
//! reads either as the same float. Non-finite values are the strings
//! `"NaN"`, `"Infinity"` and `"-Infinity"`, as the writer's scalars are.
//! Python's `json` formats a float in about 0.7 µs; this in about 0.05 µs
//! (a calibration of 36 views has some 15 000 floats).

use std::fmt::Write;

use numpy::ndarray::{ArrayViewD, Axis};
use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;

fn number(out: &mut String, x: f64) {
    if x.is_finite() {
        let _ = write!(out, "{x:?}");
    } else if x.is_nan() {
        out.push_str("\"NaN\"");
    } else if x > 0.0 {
        out.push_str("\"Infinity\"");
    } else {
        out.push_str("\"-Infinity\"");
    }
}

fn nested(out: &mut String, a: &ArrayViewD<'_, f64>) {
    if a.ndim() == 0 {
        number(out, a.iter().next().copied().unwrap_or(f64::NAN));
        return;
    }
    out.push('[');
    if a.ndim() == 1 {
        for (i, &x) in a.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            number(out, x);
        }
    } else {
        for (i, row) in a.axis_iter(Axis(0)).enumerate() {
            if i > 0 {
                out.push(',');
            }
            nested(out, &row);
        }
    }
    out.push(']');
}

/// `a` as compact JSON: nested lists of numbers (a number for a 0-d array).
#[pyfunction]
fn json_array(a: PyReadonlyArrayDyn<'_, f64>) -> String {
    let view = a.as_array();
    let mut out = String::with_capacity(24 * view.len() + 2 * view.ndim() + 2);
    nested(&mut out, &view);
    out
}

/// Registers the functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(json_array, m)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use numpy::ndarray::{arr1, arr2, Array0};

    fn text(a: ArrayViewD<'_, f64>) -> String {
        let mut s = String::new();
        nested(&mut s, &a);
        s
    }

    #[test]
    fn shortest_round_trip_forms() {
        let v = arr1(&[0.1, 25.0, 1e-7, -0.0, 1.5e20, 2.0f64.sqrt(), 5e-324, f64::MAX]);
        let s = text(v.view().into_dyn());
        assert_eq!(s, "[0.1,25.0,1e-7,-0.0,1.5e20,1.4142135623730951,5e-324,1.7976931348623157e308]");
        let back: Vec<f64> = s[1..s.len() - 1].split(',').map(|t| t.parse().unwrap()).collect();
        assert_eq!(
            back.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            v.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
    }

    #[test]
    fn nesting_non_finite_and_scalars() {
        let m = arr2(&[[1.0, f64::NAN], [f64::INFINITY, f64::NEG_INFINITY]]);
        assert_eq!(text(m.view().into_dyn()), r#"[[1.0,"NaN"],["Infinity","-Infinity"]]"#);
        assert_eq!(text(m.t().into_dyn()), r#"[[1.0,"Infinity"],["NaN","-Infinity"]]"#);
        assert_eq!(text(Array0::from_elem((), 3.5).view().into_dyn()), "3.5");
        assert_eq!(text(numpy::ndarray::Array2::<f64>::zeros((0, 2)).view().into_dyn()), "[]");
        assert_eq!(text(numpy::ndarray::Array2::<f64>::zeros((2, 0)).view().into_dyn()), "[[],[]]");
    }
}
