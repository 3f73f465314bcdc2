//! armlab's errors as Python exceptions: the hierarchy of `armlab._errors` (`ArmlabError`,
//! `ScenarioError`, a `ValueError` too, `ControllerError` with the controller's name and the
//! instant, `LogError`), and `KeyboardInterrupt` for a stop request.

use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;

/// The classes of `armlab._errors`, looked up once.
struct Classes {
    armlab: Py<PyType>,
    scenario: Py<PyType>,
    controller: Py<PyType>,
    log: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

fn classes(py: Python<'_>) -> &Classes {
    CLASSES.get_or_init(py, || {
        let m = py
            .import("armlab._errors")
            .expect("armlab._errors is part of the package");
        let get = |n: &str| -> Py<PyType> {
            m.getattr(n)
                .and_then(|c| c.cast_into::<PyType>().map_err(Into::into))
                .expect("armlab._errors defines it")
                .unbind()
        };
        Classes {
            armlab: get("ArmlabError"),
            scenario: get("ScenarioError"),
            controller: get("ControllerError"),
            log: get("LogError"),
        }
    })
}

/// An exception of class `cls` with `args`.
fn raise(py: Python<'_>, cls: &Py<PyType>, message: String) -> PyErr {
    match cls.bind(py).call1((message,)) {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

/// `ArmlabError(message)`.
pub fn armlab_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, &classes(py).armlab, message.into())
}

/// `ScenarioError(message)`: bad input.
pub fn scenario_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, &classes(py).scenario, message.into())
}

/// `LogError(message)`.
pub fn log_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, &classes(py).log, message.into())
}

/// `ControllerError(message, controller, t)`, with `cause` (the controller's own exception) as
/// its `__cause__`.
pub fn controller_error(
    py: Python<'_>,
    message: impl Into<String>,
    controller: &str,
    t_s: Option<f64>,
    cause: Option<PyErr>,
) -> PyErr {
    let e = match classes(py)
        .controller
        .bind(py)
        .call1((message.into(), controller, t_s))
    {
        Ok(e) => PyErr::from_value(e),
        Err(e) => return e,
    };
    if let Some(c) = cause {
        e.set_cause(py, Some(c));
    }
    e
}

/// The library's error as a Python exception: bad input is a `ScenarioError` with the command
/// line's message (file:line:col, key, what was expected), a stop request a
/// `KeyboardInterrupt`, anything else an `ArmlabError` with its whole chain of causes.
pub fn py_err(py: Python<'_>, e: armlab::Error) -> PyErr {
    match e {
        armlab::Error::Input(m) => scenario_error(py, m),
        armlab::Error::Interrupted { .. } => PyKeyboardInterrupt::new_err(e.to_string()),
        other => armlab_error(py, format!("{:#}", anyhow::Error::from(other))),
    }
}

/// [`py_err`] for a library error of a plain argument (a picture's size): a `ValueError`.
pub fn argument_err(py: Python<'_>, e: anyhow::Error) -> PyErr {
    match e.downcast::<armlab::Error>() {
        Ok(armlab::Error::Input(m)) => PyValueError::new_err(m),
        Ok(other) => py_err(py, other),
        Err(e) => armlab_error(py, format!("{e:#}")),
    }
}

/// The `ArmlabError` of a panic inside armlab: a bug, never the user's input.
pub fn panicked(py: Python<'_>, message: &str) -> PyErr {
    armlab_error(
        py,
        format!(
            "armlab failed inside (a panic: {message}); this is a bug in armlab, please report it with what was called"
        ),
    )
}
