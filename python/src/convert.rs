//! Python keyword arguments as the library's serde types: a Python value becomes a
//! `serde_json::Value`, which deserializes into a config struct; an unknown key or a
//! value of the wrong type is a `ValueError` that names the key's path.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

/// `obj` as JSON: `None`, booleans, integers, floats (numpy scalars included), strings,
/// lists, tuples, numpy arrays (as nested lists) and dicts with string keys.
pub fn to_json(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::Number(i.into()));
        }
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::Number(u.into()));
        }
        return Err(PyValueError::new_err(format!("`{path}`: integer out of range")));
    }
    if obj.is_instance_of::<PyFloat>() {
        return float(obj.extract::<f64>()?, path);
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = Map::new();
        for (k, v) in d.iter() {
            let key: String =
                k.extract().map_err(|_| PyTypeError::new_err(format!("`{path}`: keys must be strings, got {k}")))?;
            let sub = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
            map.insert(key, to_json(&v, &sub)?);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj.try_iter()?.enumerate().map(|(i, v)| to_json(&v?, &format!("{path}[{i}]")));
        return Ok(Value::Array(items.collect::<PyResult<_>>()?));
    }
    // numpy scalars and arrays, and anything else with `tolist` or `__index__`/`__float__`.
    if obj.hasattr("tolist")? {
        let list = obj.call_method0("tolist")?;
        if !list.is(obj) {
            return to_json(&list, path);
        }
    }
    if let Ok(i) = obj.extract::<i64>() {
        return Ok(Value::Number(i.into()));
    }
    if let Ok(x) = obj.extract::<f64>() {
        return float(x, path);
    }
    Err(PyTypeError::new_err(format!("`{path}`: cannot use a value of type {}", obj.get_type().name()?)))
}

fn float(x: f64, path: &str) -> PyResult<Value> {
    Number::from_f64(x)
        .map(Value::Number)
        .ok_or_else(|| PyValueError::new_err(format!("invalid value for `{path}`: got {x}, expected a finite number")))
}

/// Deserializes `value` into `T`; an error names the key's path (`reward.alive`).
pub fn from_json<T: serde::de::DeserializeOwned>(value: Value, what: &str) -> PyResult<T> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if path.is_empty() || path == "." {
            PyValueError::new_err(format!("{what}: {inner}"))
        } else {
            PyValueError::new_err(format!("{what}: `{path}`: {inner}"))
        }
    })
}

/// Keyword arguments (possibly `None`) as a JSON object.
pub fn kwargs_json(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Map<String, Value>> {
    match kwargs {
        None => Ok(Map::new()),
        Some(d) => match to_json(d.as_any(), "")? {
            Value::Object(m) => Ok(m),
            _ => Err(PyTypeError::new_err("keyword arguments must form a dict")),
        },
    }
}
