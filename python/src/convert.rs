//! Values across the boundary: Python values as TOML (a controller's `params`) and back, and
//! arrays read as NumPy users pass them (any real dtype, any strides, lists), with every
//! refusal naming what was read.

use numpy::{PyArrayDyn, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// A Python value as a TOML value: booleans (`bool`, `numpy.bool_`), integers (`int` and
/// NumPy's, kept as integers; one that does not fit in TOML's 64 bits is refused), floats
/// (NaN and ±∞ kept), strings, lists, tuples, arrays and dicts of these. `key` names it.
pub fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    use toml::Value as T;
    if v.is_instance_of::<PyBool>() || is_numpy(v, "bool") {
        return Ok(T::Boolean(v.is_truthy()?));
    }
    if v.is_instance_of::<PyInt>() || is_numpy(v, "integer") {
        return v.extract::<i64>().map(T::Integer).map_err(|_| {
            PyValueError::new_err(format!(
                "{key}: the integer {} does not fit in 64 bits (a scenario's integers are 64-bit); \
                 give a float if that is what it is",
                v.str().map(|s| s.to_string()).unwrap_or_default()
            ))
        });
    }
    if v.is_instance_of::<PyFloat>() || is_numpy(v, "floating") {
        return Ok(T::Float(v.extract::<f64>()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(T::String(s.to_string()));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(T::Table(to_table(d, key)?));
    }
    let items: Option<Vec<Bound<'_, PyAny>>> = if let Ok(l) = v.cast::<PyList>() {
        Some(l.iter().collect())
    } else if let Ok(t) = v.cast::<PyTuple>() {
        Some(t.iter().collect())
    } else if v.is_instance_of::<PyArrayDyn<f64>>()
        || v.hasattr("__array__")? && v.hasattr("tolist")?
    {
        Some(
            v.call_method0("tolist")?
                .cast_into::<PyList>()?
                .iter()
                .collect(),
        )
    } else {
        None
    };
    if let Some(items) = items {
        return items
            .iter()
            .enumerate()
            .map(|(i, x)| to_toml(x, &format!("{key}[{i}]")))
            .collect::<PyResult<_>>()
            .map(T::Array);
    }
    Err(PyTypeError::new_err(format!(
        "{key}: expected a number, boolean, string, list or dict, got {}",
        v.get_type().name()?
    )))
}

/// Whether `v` is an instance of `numpy.<kind>` (`bool`, `integer`, `floating`), without
/// importing NumPy for a value that is not one of its scalars.
fn is_numpy(v: &Bound<'_, PyAny>, kind: &str) -> bool {
    let ty = v.get_type();
    let from_numpy = ty.module().map(|m| m == "numpy").unwrap_or(false);
    from_numpy
        && v.py()
            .import("numpy")
            .and_then(|np| np.getattr(kind))
            .and_then(|k| v.is_instance(&k))
            .unwrap_or(false)
}

/// A Python dict as a TOML table (its keys must be strings).
pub fn to_table(d: &Bound<'_, PyDict>, at: &str) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let k: String = k.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "{at}: expected string keys, got {}",
                k.repr().map(|r| r.to_string()).unwrap_or_default()
            ))
        })?;
        let key = format!("{at}.{k}");
        t.insert(k, to_toml(&v, &key)?);
    }
    Ok(t)
}

/// A TOML value as a Python value (an integer as `int`, a float as `float`, a table as a
/// `dict`), without a text format in between (JSON would turn NaN and ±∞ into `None`).
pub fn to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    use toml::Value as T;
    Ok(match v {
        T::String(s) => PyString::new(py, s).into_any(),
        T::Integer(i) => i.into_pyobject(py)?.into_any(),
        T::Float(f) => PyFloat::new(py, *f).into_any(),
        T::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        T::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        T::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        T::Table(t) => table_to_py(py, t)?.into_any(),
    })
}

/// A TOML table as a Python dict.
pub fn table_to_py<'py>(py: Python<'py>, t: &toml::Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in t {
        d.set_item(k, to_py(py, v)?)?;
    }
    Ok(d)
}

/// The values of a 1-d argument of real numbers, in order: a float64 NumPy array of any
/// strides at once, else anything NumPy reads as an array of integers or floats (a float32 or
/// int array, a list, a tuple). Strings, complex numbers, booleans, objects and ragged lists are
/// refused, naming `what` (formatted only then).
pub fn reals_1d(v: &Bound<'_, PyAny>, what: impl std::fmt::Display) -> PyResult<Vec<f64>> {
    if let Ok(a) = v.extract::<PyReadonlyArray1<'_, f64>>() {
        return Ok(a.as_array().iter().copied().collect());
    }
    let a = real_array(v, &what)?;
    if a.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected a 1-d array, got shape {:?}",
            a.shape()
        )));
    }
    Ok(a.extract::<PyReadonlyArray1<'_, f64>>()?
        .as_array()
        .iter()
        .copied()
        .collect())
}

/// `v` as a float64 NumPy array, if NumPy reads it as an array of real numbers (integers or
/// floats of any width); refused, naming `what`, otherwise.
pub fn real_array<'py>(
    v: &Bound<'py, PyAny>,
    what: &impl std::fmt::Display,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let py = v.py();
    let np = py.import("numpy")?;
    let a = np.call_method1("asarray", (v,)).map_err(|e| {
        PyValueError::new_err(format!(
            "{what}: expected an array of numbers, got {} ({e})",
            type_name(v)
        ))
    })?;
    let kind: String = a.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        let got = match kind.as_str() {
            "U" | "S" => "strings".to_string(),
            "c" => "complex numbers".to_string(),
            "b" => "booleans".to_string(),
            _ => format!(
                "{} (an array of {})",
                type_name(v),
                a.getattr("dtype")?.str()?
            ),
        };
        return Err(PyValueError::new_err(format!(
            "{what}: expected real numbers (integers or floats), got {got}"
        )));
    }
    Ok(a.call_method1("astype", (np.getattr("float64")?,))?
        .cast_into::<PyArrayDyn<f64>>()?)
}

/// The name of a value's type, for messages.
pub fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an object".into())
}
