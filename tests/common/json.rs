//! Reading the binary's JSON documents and the reference fixtures.

use std::process::Output;

use serde_json::Value;

use super::cli::stdout;

/// Standard output as exactly one JSON document (serde_json rejects trailing data).
pub fn json(out: &Output) -> Value {
    serde_json::from_str(&stdout(out))
        .unwrap_or_else(|e| panic!("stdout is not one JSON document ({e}):\n{}", stdout(out)))
}

/// The number in `v[field]`.
pub fn num(v: &Value, field: &str) -> f64 {
    v[field]
        .as_f64()
        .unwrap_or_else(|| panic!("field {field} is not a number in {v}"))
}

/// The element of `array` with `"id": id`.
pub fn by_id<'a>(array: &'a Value, id: &str) -> &'a Value {
    array
        .as_array()
        .expect("an array")
        .iter()
        .find(|e| e["id"] == id)
        .unwrap_or_else(|| panic!("no element {id}"))
}

/// `v` itself as a number, in a reference fixture (`what` names it in the failure).
pub fn fixture_num(v: &Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("fixture: {what} is not a number"))
}
